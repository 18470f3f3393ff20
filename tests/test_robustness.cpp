// Robustness of the World: misuse is an exception that changes nothing (world.h's error
// policy), never undefined behaviour; random scenes, however extreme, stay finite and bounded.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "pbdeform/cage.h"
#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

BodySettings small_body() {
    BodySettings b;
    b.name = "b";
    b.cage = cage::lattice({0, 0.5f, 0}, {0.2f, 0.7f, 0.2f}, 0.1f, 26);
    b.radius = 0.05f;
    b.link_compliance = 1e-6f;
    return b;
}

// The world's observable state, to check a refused call left it alone.
std::vector<float> state_of(const World& w) {
    std::vector<float> out{float(w.time()), float(w.particle_count()), float(w.link_count()), float(w.collider_count()),
                           float(w.body_count()), float(w.settings().substeps), float(w.settings().iterations)};
    for (std::size_t b = 0; b < w.body_count(); ++b)
        for (Vec3 p : w.positions(w.body_at(b))) out.insert(out.end(), {p.x, p.y, p.z});
    return out;
}

template <class E = std::invalid_argument>
void expect_refused(World& w, const std::function<void()>& call, const char* what) {
    const auto before = state_of(w);
    EXPECT_THROW(call(), E) << what;
    EXPECT_EQ(state_of(w), before) << what << " changed the world";
}

}  // namespace

TEST(ApiMisuse, InvalidIdsAndIndices) {
    World w;
    const BodyId b = w.add_body(small_body());
    const ColliderId c = w.add_collider({.shape = Plane{}});
    World other;
    other.add_body(small_body());
    other.add_body(small_body());
    const BodyId foreign = other.body_at(1);  // index 1 does not exist in w

    expect_refused(w, [&] { (void)w.positions(BodyId{}); }, "null body id");
    expect_refused(w, [&] { (void)w.positions(foreign); }, "foreign body id");
    expect_refused(w, [&] { (void)w.positions(BodyId{b.index, b.generation + 1}); }, "stale body id");
    expect_refused(w, [&] { (void)w.collider_state(ColliderId{}); }, "null collider id");
    expect_refused(w, [&] { (void)w.collider_state(ColliderId{c.index + 5, 1}); }, "collider id out of range");
    expect_refused(w, [&] { (void)w.body_at(1); }, "body index");
    expect_refused(w, [&] { (void)w.collider_at(1); }, "collider index");
    expect_refused(w, [&] { (void)w.position(b, 27); }, "particle index");
    expect_refused(w, [&] { w.set_position(b, 27, {0, 0, 0}); }, "set_position index");
    expect_refused(w, [&] { w.set_position(b, 0, {kNaN, 0, 0}); }, "set_position NaN");
    expect_refused(w, [&] { w.set_position(b, 0, {0, kInf, 0}); }, "set_position inf");
    expect_refused(w, [&] { (void)w.center_of_mass(BodyId{}); }, "center_of_mass null");
    expect_refused(w, [&] { (void)w.link_strains(BodyId{7, 1}); }, "link_strains");
    expect_refused(w, [&] { (void)w.collider_linear_momentum(ColliderId{}); }, "collider momentum");
}

TEST(ApiMisuse, BadStepsAndSettings) {
    World w;
    w.add_body(small_body());
    for (float dt : {0.0f, -0.01f, kNaN, kInf, -kInf})
        expect_refused(w, [&] { w.step(dt); }, ("dt = " + std::to_string(dt)).c_str());
    expect_refused(w, [&] { w.set_substeps(0); }, "substeps 0");
    expect_refused(w, [&] { w.set_iterations(-1); }, "iterations -1");
    EXPECT_THROW(World(WorldSettings{.substeps = 0}), std::invalid_argument);
    EXPECT_THROW(World(WorldSettings{.iterations = 0}), std::invalid_argument);
    EXPECT_THROW(World(WorldSettings{.gravity = {0, kNaN, 0}}), std::invalid_argument);
    w.step(0.01f);  // still usable
    EXPECT_FALSE(w.find_non_finite());
}

TEST(ApiMisuse, BadBodiesAndColliders) {
    World w;
    w.add_body(small_body());
    auto bad_body = [&](const char* what, const std::function<void(BodySettings&)>& spoil) {
        BodySettings b = small_body();
        spoil(b);
        expect_refused(w, [&] { w.add_body(b); }, what);
    };
    bad_body("no particles", [](BodySettings& b) { b.cage = {}; });
    bad_body("NaN position", [](BodySettings& b) { b.cage.positions[3].y = kNaN; });
    bad_body("NaN mass", [](BodySettings& b) { b.mass = kNaN; });
    bad_body("zero mass", [](BodySettings& b) { b.mass = 0; });
    bad_body("mass count", [](BodySettings& b) { b.cage.masses = {1, 2}; });
    bad_body("negative particle mass", [](BodySettings& b) { b.cage.masses.assign(b.cage.positions.size(), -1.0f); });
    bad_body("NaN radius", [](BodySettings& b) { b.radius = kNaN; });
    bad_body("inf velocity", [](BodySettings& b) { b.velocity = {kInf, 0, 0}; });
    bad_body("NaN compliance", [](BodySettings& b) { b.link_compliance = kNaN; });
    bad_body("negative compliance", [](BodySettings& b) { b.link_compliance = -1; });
    bad_body("restitution", [](BodySettings& b) { b.restitution = 2; });
    bad_body("NaN damping", [](BodySettings& b) { b.damping = kNaN; });
    bad_body("link out of range", [](BodySettings& b) { b.cage.links.push_back({0, 999}); });
    bad_body("self link", [](BodySettings& b) { b.cage.links.push_back({2, 2}); });
    bad_body("colour count", [](BodySettings& b) { b.cage.link_colours.pop_back(); });
    bad_body("colour clash", [](BodySettings& b) { b.cage.link_colours.assign(b.cage.links.size(), 0); });
    bad_body("fixed out of range", [](BodySettings& b) { b.fixed = {27}; });
    bad_body("NaN yield", [](BodySettings& b) { b.plastic = {.enabled = true, .yield = kNaN}; });
    bad_body("NaN break", [](BodySettings& b) { b.break_strain = kNaN; });
    bad_body("zero-length link that can break", [](BodySettings& b) {
        b.cage.positions[1] = b.cage.positions[0];
        b.cage.link_colours.clear();
        b.cage.links = {{0, 1}};
        b.break_strain = 0.1f;
    });

    auto bad_collider = [&](const char* what, ColliderSettings c) {
        expect_refused(w, [&] { w.add_collider(c); }, what);
    };
    bad_collider("NaN sphere", {.shape = Sphere{{0, kNaN, 0}, 1}});
    bad_collider("zero radius", {.shape = Sphere{{0, 0, 0}, 0}});
    bad_collider("NaN capsule radius", {.shape = Capsule{{0, 0, 0}, {0, 1, 0}, kNaN}});
    bad_collider("zero box", {.shape = Box{{0, 0, 0}, {0, 1, 1}, {}}});
    bad_collider("box rotation", {.shape = Box{{0, 0, 0}, {1, 1, 1}, {2, 0, 0, 0}}});
    bad_collider("zero plane normal", {.shape = Plane{{0, 0, 0}, 0}});
    bad_collider("NaN plane offset", {.shape = Plane{{0, 1, 0}, kNaN}});
    bad_collider("moving plane", {.shape = Plane{}, .motion = Motion::dynamic, .mass = 1});
    bad_collider("massless dynamic", {.shape = Sphere{}, .motion = Motion::dynamic, .mass = 0});
    bad_collider("NaN mass", {.shape = Sphere{}, .motion = Motion::dynamic, .mass = kNaN});
    bad_collider("NaN velocity", {.shape = Sphere{}, .motion = Motion::dynamic, .mass = 1, .velocity = {kNaN, 0, 0}});
    bad_collider("negative friction", {.shape = Sphere{}, .friction = -1});
    bad_collider("NaN spawn", {.shape = Sphere{}, .motion = Motion::kinematic, .spawn_time = kNaN});
}

namespace {

// An executor that, inside its callbacks, tries what must not be done while stepping.
class MeddlingExecutor final : public TaskExecutor {
public:
    World* world = nullptr;
    int refused = 0, tried = 0;
    std::string not_refused;
    void parallel_for(std::size_t count, std::size_t, const std::function<void(std::size_t, std::size_t)>& body) override {
        if (world && tried == 0) {
            const std::vector<std::function<void()>> meddles = {
                [&] { world->add_body(small_body()); },
                [&] { world->add_collider({.shape = Sphere{}}); },
                [&] { world->step(0.01f); },
                [&] { world->set_substeps(3); },
                [&] { world->set_iterations(2); },
                [&] { world->set_executor(nullptr); },
                [&] { world->set_position(world->body_at(0), 0, {0, 0, 0}); },
                [&] { (void)world->save_snapshot(); },
                [&] { world->restore_snapshot({}); },
            };
            for (const auto& m : meddles) {
                ++tried;
                try {
                    m();
                    not_refused += " #" + std::to_string(tried) + " (accepted)";
                } catch (const std::logic_error& e) {
                    // std::invalid_argument derives from logic_error: insist on the plain kind.
                    if (!dynamic_cast<const std::invalid_argument*>(&e)) ++refused;
                    else not_refused += " #" + std::to_string(tried) + " (" + e.what() + ")";
                }
            }
        }
        if (count) body(0, count);
    }
    int workers() const override { return 1; }
};

class ThrowingExecutor final : public TaskExecutor {
public:
    void parallel_for(std::size_t, std::size_t, const std::function<void(std::size_t, std::size_t)>&) override {
        throw std::runtime_error("job system gone");
    }
    int workers() const override { return 1; }
};

}  // namespace

TEST(ApiMisuse, ChangingTheWorldWhileItStepsIsALogicError) {
    World w;
    w.add_body(small_body());
    w.add_collider({.shape = Plane{}});
    World twin;
    twin.add_body(small_body());
    twin.add_collider({.shape = Plane{}});

    MeddlingExecutor meddler;
    meddler.world = &w;
    w.set_executor(&meddler);
    w.step(0.01f);
    EXPECT_EQ(meddler.tried, 9);
    EXPECT_EQ(meddler.refused, 9) << meddler.not_refused;
    // Nothing was changed and the step ran as it would have.
    twin.step(0.01f);
    EXPECT_EQ(state_of(w), state_of(twin));

    // After the step (or one that ended in an exception) the World takes changes again.
    ThrowingExecutor thrower;
    w.set_executor(&thrower);
    EXPECT_THROW(w.step(0.01f), std::runtime_error);
    w.set_executor(nullptr);
    EXPECT_NO_THROW(w.add_body(small_body()));
    EXPECT_NO_THROW(w.step(0.01f));
}

// ---- numerical safety ----

namespace {

struct StressCase {
    WorldSettings ws;
    std::vector<BodySettings> bodies;
    std::vector<ColliderSettings> colliders;
    float dt;
    int frames;
    std::string describe;
};

StressCase random_case(std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    auto uni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
    auto pick = [&](int n) { return int(std::uniform_int_distribution<int>(0, n - 1)(rng)); };
    auto log_uni = [&](double a, double b) { return std::pow(10.0, uni(std::log10(a), std::log10(b))); };
    std::ostringstream d;
    StressCase c;
    c.ws.substeps = 1 + pick(20);
    c.ws.iterations = 1 + pick(3);
    c.ws.sweep = pick(2) ? Sweep::shuffled : Sweep::symmetric;
    c.ws.seed = seed;
    c.dt = float(log_uni(1e-4, 0.1));
    // Whatever the step, at most about half a second: 500 m/s stays far inside 1 km.
    c.frames = std::max(1, std::min(5, int(0.5 / double(c.dt))));
    d << "seed " << seed << ": substeps " << c.ws.substeps << ", iterations " << c.ws.iterations << ", dt " << c.dt;

    const int body_count = 1 + pick(2);
    for (int bi = 0; bi < body_count; ++bi) {
        BodySettings b;
        b.name = "b" + std::to_string(bi);
        const float spacing = float(log_uni(0.01, 0.3));
        const Vec3 lo{float(uni(-0.5, 0.5)), float(uni(0, 1.0)), float(uni(-0.5, 0.5))};
        const int kind = pick(4);
        if (kind <= 1) {
            // A lattice, flat along some axes (one layer, a line or a point) in half the cases.
            Vec3 hi = lo;
            for (int a = 0; a < 3; ++a)
                if (kind == 0 || pick(2)) hi[a] = lo[a] + spacing * float(pick(4));
            b.cage = cage::lattice(lo, hi, spacing, std::array{6, 18, 26}[std::size_t(pick(3))]);
            d << "; lattice " << spacing << " to " << hi.x - lo.x << "x" << hi.y - lo.y << "x" << hi.z - lo.z;
        } else {
            // A cloud with coincident particles and zero-length links among random ones.
            const int n = 2 + pick(30);
            for (int i = 0; i < n; ++i) {
                if (i > 0 && pick(3) == 0) b.cage.positions.push_back(b.cage.positions[std::size_t(pick(i))]);
                else b.cage.positions.push_back(lo + Vec3{float(uni(0, 0.3)), float(uni(0, 0.3)), float(uni(0, 0.3))});
            }
            const int links = pick(3 * n);
            for (int k = 0; k < links; ++k) {
                const auto i = std::uint32_t(pick(n)), j = std::uint32_t(pick(n));
                if (i != j) b.cage.links.push_back({i, j});
            }
            d << "; cloud of " << n << " with " << b.cage.links.size() << " links";
        }
        bool zero_length = false;
        for (const Link& l : b.cage.links)
            zero_length = zero_length || length(b.cage.positions[l[0]] - b.cage.positions[l[1]]) == 0;
        b.mass = float(log_uni(1e-3, 100));
        b.radius = pick(5) == 0 ? 0.0f : float(log_uni(1e-3, 0.2));
        b.link_compliance = pick(4) == 0 ? 0.0f : float(log_uni(1e-10, 1e-2));
        b.friction = float(uni(0, 1.5));
        b.restitution = float(uni(0, 1));
        b.damping = pick(2) ? 0.0f : float(log_uni(1e-2, 100));
        b.velocity = {float(uni(-20, 20)), float(uni(-20, 20)), float(uni(-20, 20))};
        if (!zero_length && pick(2)) {
            b.plastic = {.enabled = true, .yield = float(log_uni(1e-3, 0.5)), .max = float(uni(0, 1)),
                         .creep = pick(2) ? 0.0f : float(log_uni(0.1, 1e3))};
            if (pick(2)) b.break_strain = float(log_uni(1e-3, 2));
        }
        if (pick(4) == 0) b.fixed = {0};
        b.collide_with_bodies = pick(3) != 0;
        b.self_collision = pick(4) == 0;
        d << " (mass " << b.mass << ", radius " << b.radius << ", compliance " << b.link_compliance << ")";
        c.bodies.push_back(std::move(b));
    }
    c.colliders.push_back({.shape = Plane{{0, 1, 0}, 0}, .friction = float(uni(0, 1))});
    if (pick(2)) c.colliders.push_back({.shape = Box{{0, -0.05f, 0}, {1, 0.05f, 1}, {}}});
    // Projectiles at up to 500 m/s, aimed at the first body.
    const int shots = pick(3);
    for (int k = 0; k < shots; ++k) {
        const Vec3 from{float(uni(-2, 2)), float(uni(0.2, 2)), float(uni(-2, 2))};
        const Vec3 target = c.bodies[0].cage.positions[0];
        const Vec3 dir = normalize(target - from + Vec3{0, 1e-3f, 0});
        const float speed = float(log_uni(1, 500));
        const float r = float(log_uni(0.02, 0.5));
        Shape shape = Sphere{from, r};
        if (pick(3) == 0) shape = Box{from, {r, r * 0.5f, r}, normalize(Quat{1, float(uni(-1, 1)), 0, float(uni(-1, 1))})};
        else if (pick(3) == 0) shape = Capsule{from, from + Vec3{r, r, 0}, r * 0.5f};
        c.colliders.push_back({.shape = shape, .friction = float(uni(0, 1)), .restitution = float(uni(0, 1)),
                               .motion = Motion::dynamic, .mass = float(log_uni(1e-2, 1e3)), .velocity = dir * speed,
                               .angular_velocity = {float(uni(-50, 50)), 0, 0}});
        d << "; projectile " << speed << " m/s, mass " << c.colliders.back().mass;
    }
    c.describe = d.str();
    return c;
}

// Where a run left the bounds: "" when it stayed finite and within 1 km.
std::string out_of_bounds(const World& w) {
    constexpr float kBound = 1000;
    if (auto bad = w.find_non_finite()) return "non-finite particle " + std::to_string(bad->particle);
    for (std::size_t b = 0; b < w.body_count(); ++b) {
        const Aabb box = w.aabb(w.body_at(b));
        for (int a = 0; a < 3; ++a)
            if (!(std::fabs(box.min[a]) < kBound && std::fabs(box.max[a]) < kBound))
                return "body " + std::to_string(b) + " reached " + std::to_string(std::max(std::fabs(box.min[a]), std::fabs(box.max[a]))) + " m";
    }
    for (std::size_t c = 0; c < w.collider_count(); ++c) {
        const ColliderState st = w.collider_state(w.collider_at(c));
        if (!is_finite(st.position) || !is_finite(st.velocity) || !is_finite(st.angular_velocity))
            return "collider " + std::to_string(c) + " is not finite";
        if (!(length(st.position) < kBound)) return "collider " + std::to_string(c) + " left the 1 km bound";
    }
    if (!std::isfinite(w.kinetic_energy())) return "kinetic energy is not finite";
    return {};
}

}  // namespace

TEST(NumericalSafety, ThousandRandomScenesStayFiniteAndBounded) {
    int failures = 0;
    for (std::uint64_t seed = 1; seed <= 1000; ++seed) {
        StressCase c = random_case(seed);
        World w(c.ws);
        for (const auto& b : c.bodies) w.add_body(b);
        for (const auto& col : c.colliders) w.add_collider(col);
        std::string why;
        for (int f = 0; f < c.frames && why.empty(); ++f) {
            w.step(c.dt);
            why = out_of_bounds(w);
        }
        if (!why.empty() && ++failures <= 10) ADD_FAILURE() << c.describe << ": " << why;
    }
    EXPECT_EQ(failures, 0);
}
