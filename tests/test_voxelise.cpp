// cage::from_mesh: voxelising closed meshes by generalised winding number.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <map>
#include <numbers>
#include <set>

#include "pbdeform/cage.h"
#include "pbdeform/mesh.h"

using namespace pbdeform;

namespace {

// Brute-force winding number in double, one solid angle per triangle: the reference the
// tree's far-field approximation is checked against.
double exact_winding(const Mesh& m, Vec3 p) {
    double sum = 0;
    for (std::size_t t = 0; t < m.indices.size(); t += 3) {
        double v[3][3];
        for (int k = 0; k < 3; ++k) {
            const Vec3 q = m.positions[m.indices[t + std::size_t(k)]];
            v[k][0] = double(q.x) - p.x, v[k][1] = double(q.y) - p.y, v[k][2] = double(q.z) - p.z;
        }
        auto dot = [](const double* a, const double* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
        const double la = std::sqrt(dot(v[0], v[0])), lb = std::sqrt(dot(v[1], v[1])), lc = std::sqrt(dot(v[2], v[2]));
        const double bxc[3] = {v[1][1] * v[2][2] - v[1][2] * v[2][1], v[1][2] * v[2][0] - v[1][0] * v[2][2],
                               v[1][0] * v[2][1] - v[1][1] * v[2][0]};
        const double den = la * lb * lc + dot(v[0], v[1]) * lc + dot(v[1], v[2]) * la + dot(v[2], v[0]) * lb;
        sum += 2 * std::atan2(dot(v[0], bxc), den);
    }
    return sum / (4 * std::numbers::pi);
}

// Links of one colour share no particle; every link joins grid neighbours.
void expect_valid_links(const Cage& c, float spacing) {
    ASSERT_EQ(c.links.size(), c.link_colours.size());
    std::map<std::uint16_t, std::set<std::uint32_t>> used;
    for (std::size_t k = 0; k < c.links.size(); ++k) {
        auto [a, b] = c.links[k];
        ASSERT_LT(a, c.positions.size());
        ASSERT_LT(b, c.positions.size());
        auto& s = used[c.link_colours[k]];
        ASSERT_TRUE(s.insert(a).second) << "colour " << c.link_colours[k] << " twice at particle " << a;
        ASSERT_TRUE(s.insert(b).second) << "colour " << c.link_colours[k] << " twice at particle " << b;
        const float d = length(c.positions[a] - c.positions[b]);
        ASSERT_GT(d, 0.99f * spacing);
        ASSERT_LT(d, 1.01f * std::sqrt(3.0f) * spacing);
    }
}

// Grid of from_mesh: centred in the bounds, floor(extent / s) + 1 points per axis.
std::vector<Vec3> grid_points(Vec3 lo, Vec3 hi, float s) {
    int n[3];
    double start[3];
    for (int a = 0; a < 3; ++a) {
        const double e = double(hi[a]) - lo[a];
        n[a] = int(std::floor(e / s + 1e-4)) + 1;
        start[a] = lo[a] + (e - (n[a] - 1) * double(s)) / 2;
    }
    std::vector<Vec3> out;
    for (int z = 0; z < n[2]; ++z)
        for (int y = 0; y < n[1]; ++y)
            for (int x = 0; x < n[0]; ++x)
                out.push_back({float(start[0] + x * double(s)), float(start[1] + y * double(s)), float(start[2] + z * double(s))});
    return out;
}

}  // namespace

TEST(Voxelise, UnitCubeGivesTheLattice) {
    const Mesh cube = make_rounded_box({0.5f, 0.5f, 0.5f}, 0, 1);
    const auto made = cage::from_mesh(cube, 0.1f, 26);
    const Cage lattice = cage::lattice({-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f}, 0.1f, 26);
    // Points on the faces, edges and corners count as inside: the full 11^3 box.
    ASSERT_EQ(made.cage.positions.size(), 1331u);
    EXPECT_EQ(made.cage.lattice_dims, (std::array<int, 3>{11, 11, 11}));
    for (std::size_t i = 0; i < lattice.positions.size(); ++i)
        ASSERT_LT(length(made.cage.positions[i] - lattice.positions[i]), 1e-6f) << i;
    EXPECT_EQ(made.cage.links, lattice.links);
    EXPECT_EQ(made.cage.link_colours, lattice.link_colours);
    EXPECT_EQ(made.report.particles, 1331u);
    EXPECT_EQ(made.report.links, lattice.links.size());
    EXPECT_EQ(made.report.grid_points, 1331u);
    EXPECT_EQ(made.report.flipped_faces, 0u);
    EXPECT_EQ(made.report.open_edges, 0u);

    // Neighbourhoods 6 and 18 as the lattice makes them; 0 gives particles alone.
    EXPECT_EQ(cage::from_mesh(cube, 0.1f, 6).cage.links.size(), cage::lattice({-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f}, 0.1f, 6).links.size());
    EXPECT_EQ(cage::from_mesh(cube, 0.1f, 18).cage.links.size(), cage::lattice({-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f}, 0.1f, 18).links.size());
    EXPECT_TRUE(cage::from_mesh(cube, 0.1f, 0).cage.links.empty());
}

TEST(Voxelise, RoundedBoxIsNotAFullBox) {
    const Mesh box = make_rounded_box({0.5f, 0.5f, 0.5f}, 0.1f, 4);
    const auto made = cage::from_mesh(box, 0.1f, 26);
    // The 8 corners and the points along the 12 rounded edges fall outside.
    EXPECT_EQ(made.cage.positions.size(), 1331u - 12 * 9 - 8);
    EXPECT_EQ(made.cage.lattice_dims, (std::array<int, 3>{0, 0, 0}));
    expect_valid_links(made.cage, 0.1f);
}

TEST(Voxelise, TorusMatchesTheShapeAndNothingIsOutside) {
    const float R = 0.35f, r = 0.15f, s = 0.05f;
    const Mesh torus = make_torus(R, r, 64, 32);
    const auto made = cage::from_mesh(torus, s, 26);
    const Cage& c = made.cage;
    expect_valid_links(c, s);
    EXPECT_EQ(made.report.flipped_faces, 0u);
    EXPECT_EQ(made.report.open_edges, 0u);

    auto sdf = [&](Vec3 p) { return std::hypot(std::hypot(p.x, p.z) - double(R), double(p.y)) - r; };
    std::size_t surely_in = 0, maybe_in = 0;
    std::set<std::array<float, 3>> kept;
    for (Vec3 p : c.positions) kept.insert({p.x, p.y, p.z});
    const auto grid = grid_points({-R - r, -r, -R - r}, {R + r, r, R + r}, s);
    ASSERT_EQ(grid.size(), made.report.grid_points);
    for (Vec3 p : grid) {
        const bool in = kept.count({p.x, p.y, p.z}) > 0;
        surely_in += sdf(p) < -0.002;
        maybe_in += sdf(p) < 0.002;
        // The mesh is inscribed in the analytic torus to within 1.3 mm.
        if (sdf(p) < -0.002) {
            EXPECT_TRUE(in) << p.x << ' ' << p.y << ' ' << p.z;
        }
        if (sdf(p) > 0.002) {
            EXPECT_FALSE(in) << p.x << ' ' << p.y << ' ' << p.z;
        }
        // Against the exact sum over every triangle: the tree's far field changes nothing
        // but points whose winding number is within 1% of the threshold.
        // (Points on the surface are left out: there the exact sum jumps.)
        const double w = std::fabs(sdf(p)) < 0.002 ? 0.5 : exact_winding(torus, p);
        if (std::fabs(w - 0.5) > 0.01) {
            EXPECT_EQ(in, w > 0.5) << p.x << ' ' << p.y << ' ' << p.z << " w " << w;
        }
    }
    const double layer = 4 * std::numbers::pi * std::numbers::pi * R * r / (s * s);  // surface / s^2
    EXPECT_NEAR(double(c.positions.size()), double(surely_in), layer);
    EXPECT_GE(c.positions.size(), surely_in);
    EXPECT_LE(c.positions.size(), maybe_in);
}

TEST(Voxelise, SmallHoleAndFlippedFaceChangeNothing) {
    const Mesh intact = make_rounded_box({0.5f, 0.4f, 0.3f}, 0.1f, 4);
    const auto reference = cage::from_mesh(intact, 0.05f, 26);

    Mesh broken = intact;
    // Flip a triangle on one side, cut a hole on the other.
    const std::size_t flip = 3 * 10, hole = broken.indices.size() - 3 * 20;
    std::swap(broken.indices[flip + 1], broken.indices[flip + 2]);
    broken.indices.erase(broken.indices.begin() + std::ptrdiff_t(hole), broken.indices.begin() + std::ptrdiff_t(hole + 3));
    const auto made = cage::from_mesh(broken, 0.05f, 26);
    EXPECT_EQ(made.report.flipped_faces, 1u);
    EXPECT_EQ(made.report.open_edges, 3u);
    EXPECT_EQ(made.cage.positions, reference.cage.positions);
    EXPECT_EQ(made.cage.links, reference.cage.links);

    // On a coarse 12-triangle cube a flipped triangle covers half a face.
    Mesh cube;
    for (int i = 0; i < 8; ++i) cube.positions.push_back({i & 1 ? 0.5f : -0.5f, i & 2 ? 0.5f : -0.5f, i & 4 ? 0.5f : -0.5f});
    cube.indices = {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4,
                    2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
    ASSERT_EQ(cage::from_mesh(cube, 0.1f, 6).cage.positions.size(), 1331u);
    Mesh flipped = cube;
    std::swap(flipped.indices[1], flipped.indices[2]);
    EXPECT_EQ(cage::from_mesh(flipped, 0.1f, 6).cage.positions, cage::from_mesh(cube, 0.1f, 6).cage.positions);
}

TEST(Voxelise, TooThinMeshIsAClearError) {
    const Mesh thin = make_torus(0.35f, 0.01f, 32, 8);
    try {
        cage::from_mesh(thin, 0.2f, 26);
        FAIL() << "expected an error";
    } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("no grid point"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("too thin"), std::string::npos) << e.what();
    }
    EXPECT_NO_THROW(cage::from_mesh(thin, 0.005f, 6));
    EXPECT_THROW(cage::from_mesh(thin, 0, 26), std::invalid_argument);
    EXPECT_THROW(cage::from_mesh(thin, 0.05f, 7), std::invalid_argument);
    EXPECT_THROW(cage::from_mesh(thin, 1e-5f, 26), std::invalid_argument);  // too many grid points
    EXPECT_THROW(cage::from_mesh(Mesh{}, 0.05f, 26), std::invalid_argument);
}

TEST(Voxelise, ThousandsOfTrianglesWellUnderASecond) {
    const Mesh box = load_mesh(PBDEFORM_SOURCE_DIR "/examples/meshes/rounded_box.obj");
    ASSERT_GT(box.indices.size() / 3, 6000u);
    const auto t0 = std::chrono::steady_clock::now();
    const auto made = cage::from_mesh(box, 0.05f, 26);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::printf("voxelised %zu triangles at 5 cm: %zu of %zu grid points, %zu links in %.1f ms\n",
                box.indices.size() / 3, made.report.particles, made.report.grid_points, made.report.links, ms);
    EXPECT_GT(made.report.particles, 8000u);
#ifdef NDEBUG
    EXPECT_LT(ms, 500.0);
#endif
}
