// extract_rotation against the polar decomposition from Eigen's SVD (double precision).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "pbdeform/rotation.h"

namespace {

using namespace pbdeform;

Eigen::Matrix3d to_eigen(const Mat3& a) {
    Eigen::Matrix3d m;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) m(r, c) = a.m[r][c];
    return m;
}

Mat3 from_eigen(const Eigen::Matrix3d& m) {
    Mat3 a;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) a.m[r][c] = static_cast<float>(m(r, c));
    return a;
}

Eigen::Matrix3d random_rotation(std::mt19937& rng) {
    std::normal_distribution<double> n;
    return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

Eigen::Vector3d random_axis(std::mt19937& rng) {
    std::normal_distribution<double> n;
    return Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
}

// Rotation of the polar decomposition A = R P.
Eigen::Matrix3d polar_rotation(const Eigen::Matrix3d& a) {
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(a, Eigen::ComputeFullU | Eigen::ComputeFullV);
    return svd.matrixU() * svd.matrixV().transpose();
}

// Angle between the rotation of q and the rotation matrix r.
double angle_to(Quat q, const Eigen::Matrix3d& r) {
    const Eigen::Quaterniond qd(q.w, q.x, q.y, q.z);
    return Eigen::AngleAxisd(qd.normalized().toRotationMatrix().transpose() * r).angle();
}

Quat to_quat(const Eigen::Matrix3d& r) {
    const Eigen::Quaterniond q(r);
    return {static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
            static_cast<float>(q.z())};
}

// A = R U diag(s) U^T with principal stretches s uniform in [lo, hi].
struct Sample {
    Eigen::Matrix3d a, r;
};
Sample random_rs(std::mt19937& rng, double lo, double hi) {
    std::uniform_real_distribution<double> s(lo, hi);
    const Eigen::Matrix3d u = random_rotation(rng);
    const Eigen::Vector3d d(s(rng), s(rng), s(rng));
    const Eigen::Matrix3d r = random_rotation(rng);
    return {r * u * d.asDiagonal() * u.transpose(), r};
}

bool is_unit(Quat q) {
    const float n = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    return std::isfinite(n) && std::fabs(n - 1.0f) < 1e-5f;
}

TEST(Rotation, ColdStartModerateStretchMatchesSvd) {
    std::mt19937 rng(1);
    double worst = 0;
    for (int i = 0; i < 10000; ++i) {
        const Sample smp = random_rs(rng, 0.8, 1.25);
        const Mat3 a = from_eigen(smp.a);
        Quat q = quat_from_matrix(a);
        extract_rotation(a, q, 10);
        ASSERT_TRUE(is_unit(q));
        worst = std::max(worst, angle_to(q, polar_rotation(to_eigen(a))));
    }
    EXPECT_LT(worst, 1e-3);
    std::printf("cold start, stretches 0.8-1.25, 10 iterations: worst %.3g rad\n", worst);
}

TEST(Rotation, WarmStartLargeStretchMatchesSvd) {
    std::mt19937 rng(2);
    double worst = 0;
    for (int i = 0; i < 10000; ++i) {
        const Sample smp = random_rs(rng, 0.5, 2.0);
        const Mat3 a = from_eigen(smp.a);
        const Eigen::Matrix3d polar = polar_rotation(to_eigen(a));
        const Eigen::Matrix3d start = Eigen::AngleAxisd(0.05, random_axis(rng)).toRotationMatrix() * polar;
        Quat q = to_quat(start);
        extract_rotation(a, q, 10);
        ASSERT_TRUE(is_unit(q));
        worst = std::max(worst, angle_to(q, polar));
    }
    EXPECT_LT(worst, 1e-3);
    std::printf("warm start 0.05 rad off, stretches 0.5-2, 10 iterations: worst %.3g rad\n", worst);
}

// The linear convergence rate is s_max / tr(S) per iteration, so large stretches need
// the warm start: record how far four iterations get (the Skin default).
TEST(Rotation, WarmStartFourIterationsModerateStretch) {
    std::mt19937 rng(3);
    double worst = 0;
    for (int i = 0; i < 10000; ++i) {
        const Sample smp = random_rs(rng, 0.8, 1.25);
        const Mat3 a = from_eigen(smp.a);
        const Eigen::Matrix3d polar = polar_rotation(to_eigen(a));
        Quat q = to_quat(Eigen::AngleAxisd(0.05, random_axis(rng)).toRotationMatrix() * polar);
        extract_rotation(a, q, 4);
        worst = std::max(worst, angle_to(q, polar));
    }
    EXPECT_LT(worst, 2.5e-3);
    std::printf("warm start 0.05 rad off, stretches 0.8-1.25, 4 iterations: worst %.3g rad\n", worst);
}

TEST(Rotation, IdentityIsExact) {
    const Mat3 id;
    Quat q = quat_from_matrix(id);
    EXPECT_EQ(q, Quat{});
    extract_rotation(id, q, 10);
    EXPECT_EQ(q, Quat{});
    // A uniform scale of a rotation gives that rotation's quaternion.
    const Quat r = normalize(Quat{0.8f, 0.2f, -0.3f, 0.4f});
    Mat3 scaled = to_matrix(r);
    for (auto& row : scaled.m)
        for (float& v : row) v *= 1e-3f;
    const Quat c = quat_from_matrix(scaled);
    EXPECT_LT(rotation_angle_between(c, r), 1e-6f);
}

TEST(Rotation, QuatFromMatrixNeverNaN) {
    EXPECT_EQ(quat_from_matrix(Mat3::zero()), Quat{});
    Mat3 nan_matrix;
    nan_matrix.m[1][2] = std::nanf("");
    EXPECT_EQ(quat_from_matrix(nan_matrix), Quat{});
    Mat3 inf_matrix;
    inf_matrix.m[0][0] = INFINITY;
    EXPECT_EQ(quat_from_matrix(inf_matrix), Quat{});
    std::mt19937 rng(4);
    std::uniform_real_distribution<float> u(-1, 1);
    for (int i = 0; i < 10000; ++i) {
        Mat3 a;
        for (auto& row : a.m)
            for (float& v : row) v = u(rng);
        if (i % 3 == 0) a.set_col(2, a.col(0));  // rank-deficient
        ASSERT_TRUE(is_unit(quat_from_matrix(a)));
    }
    // The 180-degree rotations (trace -1) pick the right branch.
    const Mat3 flip_x = {{{1, 0, 0}, {0, -1, 0}, {0, 0, -1}}};
    EXPECT_LT(rotation_angle_between(quat_from_matrix(flip_x), Quat{0, 1, 0, 0}), 1e-6f);
}

// Rank-1, rank-2, zero and inverted matrices: the result is always a unit quaternion and,
// warm-started near the rotation the matrix came from, it stays near it (no flip).
TEST(Rotation, DegenerateMatricesStayUnitAndDoNotFlip) {
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> s(0.5, 2.0);
    double worst_rank1 = 0, worst_rank2 = 0, worst_inverted = 0;
    for (int i = 0; i < 2000; ++i) {
        const Eigen::Matrix3d r = random_rotation(rng);
        const Eigen::Matrix3d u = random_rotation(rng);
        const Eigen::Matrix3d start = Eigen::AngleAxisd(0.05, random_axis(rng)).toRotationMatrix() * r;
        auto run = [&](const Eigen::Vector3d& stretch) {
            const Mat3 a = from_eigen(r * u * stretch.asDiagonal() * u.transpose());
            Quat q = to_quat(start);
            extract_rotation(a, q, 10);
            EXPECT_TRUE(is_unit(q));
            // Also from the cold start: no NaN whatever the matrix.
            Quat c = quat_from_matrix(a);
            extract_rotation(a, c, 10);
            EXPECT_TRUE(is_unit(c));
            return angle_to(q, r);
        };
        worst_rank1 = std::max(worst_rank1, run({s(rng), 0, 0}));
        worst_rank2 = std::max(worst_rank2, run({s(rng), s(rng), 0}));
        // Mild inversion: the inverted stretch is the smallest in magnitude, so the warm
        // start's rotation stays the maximiser of tr(R^T A) and must be kept.
        std::uniform_real_distribution<double> inverted(0.05, 0.45);
        worst_inverted = std::max(worst_inverted, run({s(rng), s(rng), -inverted(rng)}));

        Quat z = to_quat(start);
        extract_rotation(Mat3::zero(), z, 10);
        EXPECT_EQ(z, to_quat(start));  // nothing to fit: the warm start is kept
    }
    // Rank 2 still fixes the rotation: it converges (more slowly, as s_max / tr S is larger).
    EXPECT_LT(worst_rank2, 0.02);
    // Rank 1 leaves the spin about the stretched axis free; inversion has no proper polar
    // rotation. Either way the warm start is only moved a little, never flipped.
    EXPECT_LT(worst_rank1, 0.1);
    EXPECT_LT(worst_inverted, 0.1);
    std::printf("worst angle to the pre-deformation rotation: rank-1 %.3g, rank-2 %.3g, inverted %.3g\n",
                worst_rank1, worst_rank2, worst_inverted);
}

// Strong inversion (the inverted stretch is larger than another): then the best proper
// rotation is the 180-degree turn Kabsch's det-corrected SVD gives, and the iteration, an
// ascent on tr(R^T A), moves towards it from the warm start: not a numerical flip but
// the answer to the fitting problem. Documented here; the skin sees it only for particles
// whose neighbourhood is turned inside out.
TEST(Rotation, StrongInversionGoesToKabschRotation) {
    std::mt19937 rng(8);
    const Eigen::Matrix3d r = random_rotation(rng);
    const Eigen::Matrix3d u = random_rotation(rng);
    const Eigen::Vector3d stretch(0.6, 1.0, -1.5);
    const Eigen::Matrix3d a = r * u * stretch.asDiagonal() * u.transpose();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(a, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d fix = Eigen::Matrix3d::Identity();
    fix(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant();
    const Eigen::Matrix3d kabsch = svd.matrixU() * fix * svd.matrixV().transpose();
    Quat q = to_quat(Eigen::AngleAxisd(0.05, random_axis(rng)).toRotationMatrix() * r);
    extract_rotation(from_eigen(a), q, 100);
    EXPECT_TRUE(is_unit(q));
    EXPECT_LT(angle_to(q, kabsch), 1e-3);
    EXPECT_GT(angle_to(q, r), 3.0);
}

// A fully inverted matrix (A = -R): the iteration does not jump to a distant rotation.
TEST(Rotation, FullInversionKeepsWarmStart) {
    std::mt19937 rng(6);
    for (int i = 0; i < 1000; ++i) {
        const Eigen::Matrix3d r = random_rotation(rng);
        const Mat3 a = from_eigen(-r);
        Quat q = to_quat(r);
        extract_rotation(a, q, 10);
        ASSERT_TRUE(is_unit(q));
        EXPECT_LT(angle_to(q, r), 1e-3);
    }
}

// For A = I, R = [[0,1,0],[1,0,0],[0,0,-1]] (180 degrees about (1,1,0)/sqrt 2) is a
// stationary point: every R_c x A_c cancels, omega = 0, and a start exactly there never
// moves. It is the maximum of the misfit, so it is unstable: any perturbation escapes to
// the identity. The cold start (quat_from_matrix(I) = identity) never lands on it.
TEST(Rotation, StationaryPointForIdentity) {
    const Mat3 id;
    const Mat3 stationary = {{{0, 1, 0}, {1, 0, 0}, {0, 0, -1}}};
    const Quat qs = quat_from_matrix(stationary);
    EXPECT_LT(rotation_angle_between(qs, quat_from_axis_angle({1, 1, 0}, 3.14159265f)), 1e-6f);
    Quat q = qs;
    extract_rotation(id, q, 100);
    EXPECT_EQ(q, qs);

    Quat perturbed = quat_from_axis_angle({0.3f, -0.5f, 0.8f}, 1e-2f) * qs;
    extract_rotation(id, perturbed, 30);
    EXPECT_LT(rotation_angle_between(perturbed, Quat{}), 1e-6f);

    Quat cold = quat_from_matrix(id);
    extract_rotation(id, cold, 10);
    EXPECT_EQ(cold, Quat{});
}

TEST(Rotation, BatchIsBitIdenticalToScalar) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-1, 1);
    const std::size_t n = 1003;  // not a multiple of the lane count
    std::vector<Mat3> a(n);
    std::vector<Quat> batch(n), scalar(n);
    for (std::size_t i = 0; i < n; ++i) {
        for (auto& row : a[i].m)
            for (float& v : row) v = u(rng);
        if (i % 5 == 0) a[i] = Mat3{};  // converges at once: exercises the lane masks
        if (i % 7 == 0) a[i] = Mat3::zero();
        batch[i] = scalar[i] = quat_from_matrix(a[i]);
    }
    for (int iterations : {0, 1, 4, 10}) {
        std::vector<Quat> b = batch, s = scalar;
        extract_rotations(a, b, iterations);
        for (std::size_t i = 0; i < n; ++i) extract_rotation(a[i], s[i], iterations);
        for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(b[i], s[i]) << "element " << i;
    }
}

TEST(Rotation, AngleBetween) {
    const Quat a = quat_from_axis_angle({0, 0, 1}, 0.3f);
    EXPECT_NEAR(rotation_angle_between(a, Quat{}), 0.3f, 1e-6f);
    const Quat neg{-a.w, -a.x, -a.y, -a.z};
    EXPECT_NEAR(rotation_angle_between(a, neg), 0.0f, 1e-6f);  // q and -q: one rotation
}

}  // namespace
