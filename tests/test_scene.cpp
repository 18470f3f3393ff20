// Scene files: what loads, and one clear line per problem for what does not.
#include <gtest/gtest.h>

#include <string>

#include "pbdeform/scene.h"

using namespace pbdeform;

namespace {

io::SceneResult parse(const std::string& text) { return io::parse_scene(text, "scene.json"); }

std::string joined(const io::SceneResult& r) {
    std::string s;
    for (auto& e : r.errors) s += e + "\n";
    return s;
}

const char* kBody = R"("lattice": { "min": [0, 0, 0], "max": [0.2, 0.2, 0.2], "spacing": 0.1 })";

std::string body(const std::string& extra) {
    return std::string(R"({ "format": "pbdeform/scene@1", "bodies": [ { "name": "b", )") + kBody + extra + " } ] }";
}

}  // namespace

TEST(Scene, DefaultsFollowTheContract) {
    auto r = parse(R"({ "format": "pbdeform/scene@1", "bodies": [ { )" + std::string(kBody) + " } ] }");
    ASSERT_TRUE(r.ok()) << joined(r);
    const auto& s = *r.scene;
    EXPECT_DOUBLE_EQ(s.duration, 2.0);
    EXPECT_FLOAT_EQ(s.solver.dt, 1.0f / 60);
    EXPECT_EQ(s.solver.substeps, 10);
    EXPECT_EQ(s.solver.iterations, 1);
    EXPECT_FLOAT_EQ(s.solver.gravity.y, -9.81f);
    EXPECT_EQ(s.solver.threads, 1);
    ASSERT_EQ(s.bodies.size(), 1u);
    const auto& b = s.bodies[0];
    EXPECT_EQ(b.name, "body0");
    EXPECT_EQ(b.cage.positions.size(), 27u);
    EXPECT_FLOAT_EQ(b.mass, 1.0f);
    EXPECT_FLOAT_EQ(b.radius, 0.05f);  // spacing / 2
    EXPECT_TRUE(b.cage.links.empty());
}

TEST(Scene, LatticeOrderIsXFastest) {
    auto r = parse(R"({ "bodies": [ { "lattice": { "min": [0, 0, 0], "max": [0.2, 0.1, 0.3], "spacing": 0.1 },
                       "links": { "neighbourhood": 6 } } ] })");
    ASSERT_TRUE(r.ok()) << joined(r);
    const auto& p = r.scene->bodies[0].cage.positions;
    ASSERT_EQ(p.size(), 3u * 2 * 4);
    // index = ix + nx * (iy + ny * iz)
    EXPECT_FLOAT_EQ(p[1].x, 0.1f);
    EXPECT_FLOAT_EQ(p[3].y, 0.1f);
    EXPECT_FLOAT_EQ(p[6].z, 0.1f);
    EXPECT_FLOAT_EQ(p[1 + 3 * (1 + 2 * 2)].z, 0.2f);
}

TEST(Scene, ParticlesPairsPinsAndColliders) {
    auto r = parse(R"({
      "format": "pbdeform/scene@1", "duration": 0.5,
      "solver": { "dt": 0.01, "substeps": 4, "iterations": 2, "gravity": [0, -1, 0], "threads": 0, "sweep": "symmetric" },
      "bodies": [ { "name": "chain", "particles": { "positions": [[0,1,0],[0.1,1,0],[0.2,1,0]], "masses": [1, 2, 3] },
                    "fixed": [0], "pin": [ { "min": [0.15, 0.9, -1], "max": [0.25, 1.1, 1] } ],
                    "links": { "pairs": [[0,1],[1,2]], "compliance": 1e-6 }, "friction": 0.3, "restitution": 0.2,
                    "damping": 0.1, "velocity": [1, 0, 0], "_comment": "ignored" } ],
      "colliders": [ { "type": "plane", "normal": [0, 2, 0], "offset": 0.5 },
                     { "type": "sphere", "center": [1, 2, 3], "radius": 0.5, "friction": 0.1 },
                     { "type": "box", "center": [0, 0, 0], "half_extents": [1, 2, 3], "rotation": [0.7071068, 0.7071068, 0, 0] },
                     { "type": "capsule", "a": [0, 0, 0], "b": [0, 1, 0], "radius": 0.1, "restitution": 0.5 } ] })");
    ASSERT_TRUE(r.ok()) << joined(r);
    const auto& s = *r.scene;
    EXPECT_EQ(s.solver.threads, 0);
    EXPECT_EQ(s.solver.sweep, Sweep::symmetric);
    const auto& b = s.bodies[0];
    EXPECT_EQ(b.cage.masses, (std::vector<float>{1, 2, 3}));
    EXPECT_EQ(b.fixed, (std::vector<std::uint32_t>{0, 2}));
    EXPECT_EQ(b.cage.links.size(), 2u);
    EXPECT_FLOAT_EQ(b.radius, 0.01f);
    ASSERT_EQ(s.colliders.size(), 4u);
    EXPECT_FLOAT_EQ(std::get<Plane>(s.colliders[0].settings.shape).normal.y, 1.0f);  // normalised
    EXPECT_FLOAT_EQ(s.colliders[1].settings.friction, 0.1f);
    EXPECT_EQ(s.colliders[3].type, "capsule");
    World w = io::make_world(s);
    EXPECT_EQ(w.particle_count(), 3u);
    EXPECT_EQ(w.collider_count(), 4u);
}

struct BadCase {
    const char* name;
    std::string text;
    std::string pointer;  // expected in the error line
    std::string words;    // also expected
};

class BadScene : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadScene, OneClearLineNamingFilePointerAndExpectation) {
    const BadCase& c = GetParam();
    auto r = parse(c.text);
    ASSERT_FALSE(r.ok()) << c.name;
    ASSERT_FALSE(r.errors.empty());
    bool found = false;
    for (const auto& e : r.errors) {
        EXPECT_EQ(e.rfind("scene.json: ", 0), 0u) << e;
        EXPECT_EQ(e.find('\n'), std::string::npos) << e;
        if (e.find(c.pointer) != std::string::npos && e.find(c.words) != std::string::npos) found = true;
    }
    EXPECT_TRUE(found) << c.name << ": wanted '" << c.pointer << "' and '" << c.words << "' in:\n" << joined(r);
}

INSTANTIATE_TEST_SUITE_P(
    Inputs, BadScene,
    ::testing::Values(
        BadCase{"syntax", R"({ "bodies": [ )", "line 1, column", "invalid JSON"},
        BadCase{"syntax_line", "{\n  \"duration\": 1,\n  \"bodies\": [ }\n", "line 3, column", "invalid JSON"},
        BadCase{"nan_literal", R"({ "duration": NaN })", "line 1, column", "invalid JSON"},
        BadCase{"overflow", R"({ "duration": 1e999 })", "line 1", "invalid JSON"},
        BadCase{"not_object", R"([1, 2])", "scene.json: /:", "expected an object"},
        BadCase{"wrong_format", R"({ "format": "pbdeform/scene@2" })", "/format", "pbdeform/scene@1"},
        BadCase{"unknown_top_key", R"({ "bodys": [] })", "/bodys", "unknown key"},
        BadCase{"dt_zero", R"({ "solver": { "dt": 0 } })", "/solver/dt", "> 0"},
        BadCase{"dt_negative", R"({ "solver": { "dt": -0.01 } })", "/solver/dt", "found -0.01"},
        BadCase{"dt_string", R"({ "solver": { "dt": "fast" } })", "/solver/dt", "found the string \"fast\""},
        BadCase{"substeps_zero", R"({ "solver": { "substeps": 0 } })", "/solver/substeps", "integer >= 1"},
        BadCase{"substeps_fraction", R"({ "solver": { "substeps": 2.5 } })", "/solver/substeps", "found 2.5"},
        BadCase{"iterations_bool", R"({ "solver": { "iterations": true } })", "/solver/iterations", "found true"},
        BadCase{"gravity_short", R"({ "solver": { "gravity": [0, -9.81] } })", "/solver/gravity", "3 numbers"},
        BadCase{"gravity_null", R"({ "solver": { "gravity": [0, null, 0] } })", "/solver/gravity/1", "found null"},
        BadCase{"bad_sweep", R"({ "solver": { "sweep": "random" } })", "/solver/sweep", "symmetric"},
        BadCase{"bodies_object", R"({ "bodies": {} })", "/bodies", "array of bodies"},
        BadCase{"no_shape", R"({ "bodies": [ { "name": "x" } ] })", "/bodies/0", "shape source"},
        BadCase{"two_shapes", R"({ "bodies": [ { "lattice": { "min": [0,0,0], "max": [1,1,1], "spacing": 0.5 },
                                                  "particles": { "positions": [[0,0,0]] } } ] })", "/bodies/0", "found 2"},
        BadCase{"negative_spacing", R"({ "bodies": [ { "lattice": { "min": [0,0,0], "max": [1,1,1], "spacing": -0.1 } } ] })",
                "/bodies/0/lattice/spacing", "> 0"},
        BadCase{"missing_spacing", R"({ "bodies": [ { "lattice": { "min": [0,0,0], "max": [1,1,1] } } ] })",
                "/bodies/0/lattice/spacing", "missing key"},
        BadCase{"max_below_min", R"({ "bodies": [ { "lattice": { "min": [0,0,0], "max": [1,-1,1], "spacing": 0.1 } } ] })",
                "/bodies/0/lattice/max", "max >= min"},
        BadCase{"huge_lattice", R"({ "bodies": [ { "lattice": { "min": [0,0,0], "max": [100,100,100], "spacing": 0.01 } } ] })",
                "/bodies/0/lattice/spacing", "at most 16777216 particles"},
        BadCase{"empty_particles", R"({ "bodies": [ { "particles": { "positions": [] } } ] })",
                "/bodies/0/particles/positions", "at least one particle"},
        BadCase{"bad_position", R"({ "bodies": [ { "particles": { "positions": [[0,0,0],[1,"a",0]] } } ] })",
                "/bodies/0/particles/positions/1/1", "finite number"},
        BadCase{"mass_count", R"({ "bodies": [ { "particles": { "positions": [[0,0,0]], "masses": [1, 2] } } ] })",
                "/bodies/0/particles/masses", "one mass per particle"},
        BadCase{"mass_negative", body(R"(, "mass": -1)"), "/bodies/0/mass", "> 0"},
        BadCase{"pair_out_of_range", R"({ "bodies": [ { "particles": { "positions": [[0,0,0]] }, "links": { "pairs": [[0, 3]] } } ] })",
                "/bodies/0/links/pairs/0/1", "[0, 1)"},
        BadCase{"pair_self", R"({ "bodies": [ { "particles": { "positions": [[0,0,0],[1,0,0]] }, "links": { "pairs": [[1, 1]] } } ] })",
                "/bodies/0/links/pairs/0", "two different particles"},
        BadCase{"pair_negative", R"({ "bodies": [ { "particles": { "positions": [[0,0,0],[1,0,0]] }, "links": { "pairs": [[-1, 1]] } } ] })",
                "/bodies/0/links/pairs/0/0", "found -1"},
        BadCase{"bad_neighbourhood", body(R"(, "links": { "neighbourhood": 8 })"), "/bodies/0/links/neighbourhood", "6, 18 or 26"},
        BadCase{"neighbourhood_on_particles", R"({ "bodies": [ { "particles": { "positions": [[0,0,0]] }, "links": { "neighbourhood": 6 } } ] })",
                "/bodies/0/links/neighbourhood", "lattice"},
        BadCase{"negative_compliance", body(R"(, "links": { "neighbourhood": 6, "compliance": -1e-6 })"), "/bodies/0/links/compliance", ">= 0"},
        BadCase{"fixed_out_of_range", body(R"(, "fixed": [27])"), "/bodies/0/fixed/0", "[0, 27)"},
        BadCase{"pin_empty", body(R"(, "pin": [ { "min": [5,5,5], "max": [6,6,6] } ])"), "/bodies/0/pin/0", "at least one particle"},
        BadCase{"restitution_range", body(R"(, "restitution": 1.5)"), "/bodies/0/restitution", "[0, 1]"},
        BadCase{"unknown_body_key", body(R"(, "stiffness": 3)"), "/bodies/0/stiffness", "unknown key"},
        BadCase{"duplicate_name", R"({ "bodies": [ { "name": "a", "particles": { "positions": [[0,0,0]] } },
                                                   { "name": "a", "particles": { "positions": [[0,0,0]] } } ] })",
                "/bodies/1/name", "unique name"},
        BadCase{"collider_type", R"({ "colliders": [ { "type": "cone" } ] })", "/colliders/0/type", "found the string \"cone\""},
        BadCase{"collider_no_type", R"({ "colliders": [ { "center": [0,0,0] } ] })", "/colliders/0/type", "missing key"},
        BadCase{"sphere_radius", R"({ "colliders": [ { "type": "sphere", "center": [0,0,0], "radius": 0 } ] })",
                "/colliders/0/radius", "> 0"},
        BadCase{"box_rotation", R"({ "colliders": [ { "type": "box", "center": [0,0,0], "half_extents": [1,1,1], "rotation": [2,0,0,0] } ] })",
                "/colliders/0/rotation", "unit quaternion"},
        BadCase{"box_extents", R"({ "colliders": [ { "type": "box", "center": [0,0,0], "half_extents": [1,0,1] } ] })",
                "/colliders/0/half_extents", "> 0"},
        BadCase{"plane_zero_normal", R"({ "colliders": [ { "type": "plane", "normal": [0,0,0] } ] })", "/colliders/0/normal", "non-zero"},
        BadCase{"capsule_missing_b", R"({ "colliders": [ { "type": "capsule", "a": [0,0,0], "radius": 0.1 } ] })",
                "/colliders/0/b", "missing key"},
        BadCase{"tets_model", body(R"(, "tets": { "model": "rubber" })"), "/bodies/0/tets/model", "\"volume\" or \"neo_hookean\""},
        BadCase{"skin_missing_mesh", body(R"(, "skin": { "mesh": "x.obj" })"), "/bodies/0/skin/mesh", "cannot load 'x.obj': "},
        BadCase{"plastic_no_yield", body(R"(, "links": { "neighbourhood": 6, "plastic": { "max": 0.1 } })"), "/bodies/0/links/plastic/yield", "missing key"},
        BadCase{"break_negative", body(R"(, "links": { "neighbourhood": 6, "break": -0.5 })"), "/bodies/0/links/break", "> 0"},
        BadCase{"mesh_collider_missing_file", R"({ "colliders": [ { "type": "mesh", "mesh": "a.obj" } ] })", "/colliders/0/mesh", "cannot load"},
        BadCase{"spacing_beyond_float", R"({ "bodies": [ { "lattice": { "min": [0,0,0], "max": [0,0,0], "spacing": 1e99 } } ] })",
                "/bodies/0/lattice/spacing", "within float range"},
        BadCase{"spacing_below_float", R"({ "bodies": [ { "lattice": { "min": [0,0,0], "max": [0,0,0], "spacing": 1e-99 } } ] })",
                "/bodies/0/lattice/spacing", "within float range"},
        BadCase{"control_character_in_key", R"({ "a\u0001\nb": 1 })", "/a\\u0001\\nb", "unknown key"},
        BadCase{"duration_negative", R"({ "duration": -1 })", "/duration", ">= 0"}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

TEST(Scene, EveryProblemIsReportedNotJustTheFirst) {
    auto r = parse(R"({ "solver": { "dt": 0, "substeps": 0 }, "bodies": [ { "mass": -1 } ], "extra": 1 })");
    ASSERT_FALSE(r.ok());
    EXPECT_GE(r.errors.size(), 4u) << joined(r);
}

TEST(Scene, MissingFileIsReported) {
    auto r = io::load_scene("/nonexistent/scene.json");
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.errors[0].find("/nonexistent/scene.json"), std::string::npos);
}
