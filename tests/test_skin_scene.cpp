// Scenes with "mesh_cage" and "skin": loading, errors, the skinned impact scene in-process,
// and the command's skinned OBJ frames and --gltf animation.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <unistd.h>

#include "pbdeform/scene.h"
#include "pbdeform/skin.h"

using namespace pbdeform;
namespace fs = std::filesystem;

namespace {

const fs::path kExamples = fs::path(PBDEFORM_SOURCE_DIR) / "examples";

std::string joined(const io::SceneResult& r) {
    std::string s;
    for (const auto& e : r.errors) s += e + "\n";
    return s;
}

// A scene with one body whose keys are `body`, parsed as if it sat in examples/.
io::SceneResult parse_body(const std::string& body) {
    return io::parse_scene(R"({ "format": "pbdeform/scene@1", "bodies": [ { "name": "b", )" + body + " } ] }",
                           "scene.json", kExamples);
}

const char* kCage = R"("mesh_cage": { "mesh": "meshes/torus.obj", "spacing": 0.05 })";

struct BadCase {
    std::string body;
    std::string pointer;  // the line must name it ...
    std::string words;    // ... and say this
};

class BadSkinScene : public ::testing::TestWithParam<BadCase> {};

// Rigid fit of the rest particles X onto the current x (Kabsch about the centres of mass).
struct Rigid {
    Eigen::Matrix3d r;
    Eigen::Vector3d c0, c;
    Vec3 operator()(Vec3 p) const {
        const Eigen::Vector3d q = r * (Eigen::Vector3d(p.x, p.y, p.z) - c0) + c;
        return {float(q.x()), float(q.y()), float(q.z())};
    }
};
Rigid best_fit(const std::vector<Vec3>& rest, const std::vector<Vec3>& now) {
    Eigen::Vector3d c0 = Eigen::Vector3d::Zero(), c = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < rest.size(); ++i) {
        c0 += Eigen::Vector3d(rest[i].x, rest[i].y, rest[i].z);
        c += Eigen::Vector3d(now[i].x, now[i].y, now[i].z);
    }
    c0 /= double(rest.size());
    c /= double(rest.size());
    Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
    for (std::size_t i = 0; i < rest.size(); ++i)
        h += (Eigen::Vector3d(now[i].x, now[i].y, now[i].z) - c) *
             (Eigen::Vector3d(rest[i].x, rest[i].y, rest[i].z) - c0).transpose();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
    d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
    return {svd.matrixU() * d * svd.matrixV().transpose(), c0, c};
}

int run_cli(const std::string& args) {
    const std::string cmd = std::string(PBDEFORM_CLI) + " " + args + " 2>/dev/null";
    const int rc = std::system(cmd.c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

class SkinCli : public ::testing::Test {
protected:
    void SetUp() override {
        if (std::string(PBDEFORM_CLI).empty()) GTEST_SKIP() << "built without the command";
        dir_ = fs::temp_directory_path() / ("pbdeform-skin-cli-" + std::to_string(::getpid()));
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override {
        if (!dir_.empty()) fs::remove_all(dir_);
    }
    fs::path dir_;
};

std::vector<float> read_floats(const nlohmann::json& j, const std::string& bin, int index) {
    const auto& acc = j["accessors"][std::size_t(index)];
    const auto& view = j["bufferViews"][acc["bufferView"].get<std::size_t>()];
    const std::size_t comps = acc["type"] == "VEC3" ? 3 : acc["type"] == "VEC2" ? 2 : 1;
    const std::size_t offset = view.value("byteOffset", std::size_t(0)) + acc.value("byteOffset", std::size_t(0));
    std::vector<float> out(acc["count"].get<std::size_t>() * comps);
    std::memcpy(out.data(), bin.data() + offset, out.size() * sizeof(float));
    return out;
}

// Morph target t's position differences as a viewer plays them at its key: the sparse,
// normalised 16-bit values of `pbdeform run --gltf` times the animation's weight for t.
std::vector<float> target_delta(const nlohmann::json& j, const std::string& bin, std::size_t t) {
    const auto& acc = j["accessors"][j["meshes"][0]["primitives"][0]["targets"][t]["POSITION"].get<std::size_t>()];
    const auto& weights = j["accessors"][j["animations"][0]["samplers"][0]["output"].get<std::size_t>()];
    const auto& wv = j["bufferViews"][weights["sparse"]["values"]["bufferView"].get<std::size_t>()];
    float weight = 0;
    std::memcpy(&weight, bin.data() + wv["byteOffset"].get<std::size_t>() + 4 * t, 4);
    std::vector<float> out(3 * acc["count"].get<std::size_t>(), 0.0f);
    const auto& sp = acc["sparse"];
    const auto& iv = j["bufferViews"][sp["indices"]["bufferView"].get<std::size_t>()];
    const auto& vv = j["bufferViews"][sp["values"]["bufferView"].get<std::size_t>()];
    const bool wide = sp["indices"]["componentType"] == 5125;
    for (std::size_t k = 0; k < sp["count"].get<std::size_t>(); ++k) {
        std::uint32_t index = 0;
        std::memcpy(&index, bin.data() + iv["byteOffset"].get<std::size_t>() + (wide ? 4 : 2) * k, wide ? 4 : 2);
        for (std::size_t c = 0; c < 3; ++c) {
            std::int16_t q = 0;
            std::memcpy(&q, bin.data() + vv["byteOffset"].get<std::size_t>() + 6 * k + 2 * c, 2);
            out[3 * index + c] = weight * float(q) / 32767.0f;
        }
    }
    return out;
}

}  // namespace

TEST(SkinScene, MeshCageAndSkinLoad) {
    auto r = parse_body(std::string(kCage) + R"(, "links": { "neighbourhood": 18, "compliance": 1e-4 },
        "skin": { "mesh": "meshes/torus.obj", "max_influences": 6, "method": "dual_quaternion", "rotation_iterations": 8 })");
    ASSERT_TRUE(r.ok()) << joined(r);
    const io::Scene& s = *r.scene;
    ASSERT_EQ(s.bodies.size(), 1u);
    ASSERT_EQ(s.skins.size(), 1u);
    ASSERT_EQ(s.mesh_cages.size(), 1u);
    const BodySettings& b = s.bodies[0];
    EXPECT_FLOAT_EQ(b.radius, 0.025f);  // spacing / 2
    const auto made = cage::from_mesh(load_mesh(kExamples / "meshes/torus.obj"), 0.05f, 18);
    EXPECT_EQ(b.cage.positions, made.cage.positions);
    EXPECT_EQ(b.cage.links, made.cage.links);
    ASSERT_TRUE(s.mesh_cages[0]);
    EXPECT_EQ(s.mesh_cages[0]->report.particles, b.cage.positions.size());
    EXPECT_EQ(s.mesh_cages[0]->report.links, b.cage.links.size());
    EXPECT_FLOAT_EQ(s.mesh_cages[0]->spacing, 0.05f);
    ASSERT_TRUE(s.skins[0]);
    EXPECT_EQ(s.skins[0]->mesh.positions.size(), load_mesh(kExamples / "meshes/torus.obj").positions.size());
    EXPECT_EQ(s.skins[0]->settings.max_influences, 6);
    EXPECT_EQ(s.skins[0]->settings.method, SkinSettings::Method::dual_quaternion);
    EXPECT_EQ(s.skins[0]->settings.rotation_iterations, 8);

    // Defaults, and a skin on a lattice body; bodies without them get empty slots.
    r = io::parse_scene(R"({ "bodies": [ { "name": "a", "lattice": { "min": [0, 0, 0], "max": [1, 1, 1], "spacing": 0.5 },
                                           "skin": { "mesh": "meshes/rounded_box.obj" } },
                                         { "name": "b", "lattice": { "min": [0, 0, 0], "max": [1, 1, 1], "spacing": 0.5 } } ] })",
                        "scene.json", kExamples);
    ASSERT_TRUE(r.ok()) << joined(r);
    ASSERT_EQ(r.scene->skins.size(), 2u);
    ASSERT_TRUE(r.scene->skins[0]);
    EXPECT_FALSE(r.scene->skins[1]);
    EXPECT_FALSE(r.scene->mesh_cages[0]);
    EXPECT_EQ(r.scene->skins[0]->settings.max_influences, 4);
    EXPECT_EQ(r.scene->skins[0]->settings.method, SkinSettings::Method::linear);

    // Paths are relative to the scene file, wherever the process runs.
    const fs::path cwd = fs::current_path();
    fs::current_path(fs::temp_directory_path());
    auto loaded = io::load_scene(kExamples / "skinned_cube.json");
    fs::current_path(cwd);
    ASSERT_TRUE(loaded.ok()) << joined(loaded);
    EXPECT_TRUE(loaded.scene->skins[0]);
    EXPECT_TRUE(loaded.scene->mesh_cages[0]);
}

TEST_P(BadSkinScene, NamesThePointer) {
    const auto r = parse_body(GetParam().body);
    ASSERT_FALSE(r.ok());
    ASSERT_EQ(r.errors.size(), 1u) << joined(r);
    const std::string& e = r.errors[0];
    EXPECT_EQ(e.rfind("scene.json: " + GetParam().pointer + ": ", 0), 0u) << e;
    EXPECT_NE(e.find(GetParam().words), std::string::npos) << e;
}

INSTANTIATE_TEST_SUITE_P(
    Cases, BadSkinScene,
    ::testing::Values(
        BadCase{R"("mesh_cage": { "mesh": "meshes/nope.obj", "spacing": 0.05 })", "/bodies/0/mesh_cage/mesh",
                "cannot load 'meshes/nope.obj': "},
        BadCase{R"("mesh_cage": { "mesh": 3, "spacing": 0.05 })", "/bodies/0/mesh_cage/mesh", "expected the path"},
        BadCase{R"("mesh_cage": { "spacing": 0.05 })", "/bodies/0/mesh_cage/mesh", "missing key"},
        BadCase{R"("mesh_cage": { "mesh": "meshes/torus.obj", "spacing": 0 })", "/bodies/0/mesh_cage/spacing",
                "expected a spacing in metres > 0, found 0"},
        BadCase{R"("mesh_cage": { "mesh": "meshes/torus.obj", "spacing": "fine" })", "/bodies/0/mesh_cage/spacing",
                "expected a spacing in metres > 0"},
        BadCase{R"("mesh_cage": { "mesh": "meshes/torus.obj" })", "/bodies/0/mesh_cage/spacing", "missing key"},
        // One grid point, in the torus's hole.
        BadCase{R"("mesh_cage": { "mesh": "meshes/torus.obj", "spacing": 5 })", "/bodies/0/mesh_cage/spacing",
                "no grid point"},
        BadCase{R"("mesh_cage": { "mesh": "meshes/torus.obj", "spacing": 1e-4 })", "/bodies/0/mesh_cage/spacing",
                "raise it"},
        BadCase{R"("mesh_cage": { "mesh": "meshes/torus.obj", "spacing": 0.1, "offset": 1 })",
                "/bodies/0/mesh_cage/offset", "unknown key"},
        BadCase{std::string(kCage) + R"(, "links": { "neighbourhood": 7 })", "/bodies/0/links/neighbourhood",
                "6, 18 or 26"},
        BadCase{std::string(kCage) + R"(, "skin": { "mesh": "meshes/torus.obj", "max_influences": 0 })",
                "/bodies/0/skin/max_influences", "expected an integer in 1..8, found 0"},
        BadCase{std::string(kCage) + R"(, "skin": { "mesh": "meshes/torus.obj", "max_influences": 9 })",
                "/bodies/0/skin/max_influences", "1..8"},
        BadCase{std::string(kCage) + R"(, "skin": { "mesh": "meshes/missing.glb" })", "/bodies/0/skin/mesh",
                "cannot load 'meshes/missing.glb': "},
        BadCase{std::string(kCage) + R"(, "skin": { "max_influences": 4 })", "/bodies/0/skin/mesh", "missing key"},
        BadCase{std::string(kCage) + R"(, "skin": { "mesh": "meshes/torus.obj", "method": "cubic" })",
                "/bodies/0/skin/method", "\"linear\" or \"dual_quaternion\""},
        BadCase{std::string(kCage) + R"(, "skin": { "mesh": "meshes/torus.obj", "rotation_iterations": -1 })",
                "/bodies/0/skin/rotation_iterations", "0..100"},
        BadCase{std::string(kCage) + R"(, "skin": { "mesh": "meshes/torus.obj", "weights": 1 })",
                "/bodies/0/skin/weights", "unknown key"},
        BadCase{std::string(kCage) + R"(, "skin": "meshes/torus.obj")", "/bodies/0/skin", "expected an object"}));

TEST(SkinScene, ImpactDeformsTheRenderMeshWithItsCage) {
    auto r = io::load_scene(kExamples / "skinned_cube.json");
    ASSERT_TRUE(r.ok()) << joined(r);
    const io::Scene& scene = *r.scene;
    World world = io::make_world(scene);
    ASSERT_TRUE(scene.skins[0] && scene.mesh_cages[0]);
    const BodyId body = world.body_at(0);
    Skin skin(scene.skins[0]->mesh, world, body, scene.skins[0]->settings);
    const float spacing = scene.mesh_cages[0]->spacing;
    const std::vector<Vec3> rest_particles = world.positions(body);
    const std::vector<Vec3> rest_mesh = scene.skins[0]->mesh.positions;

    // The rest cage gives the rest mesh.
    skin.update(world, body);
    for (std::size_t v = 0; v < rest_mesh.size(); ++v) ASSERT_LT(length(skin.positions()[v] - rest_mesh[v]), 1e-5f);

    float worst_mesh = 0, worst_cage = 0;
    const long frames = std::lround(1.2 / double(scene.solver.dt));
    for (long f = 1; f <= frames; ++f) {
        world.step(scene.solver.dt);
        skin.update(world, body);
        const std::vector<Vec3> x = world.positions(body);
        const Rigid fit = best_fit(rest_particles, x);
        float mesh_dev = 0, cage_dev = 0;
        for (std::size_t v = 0; v < rest_mesh.size(); ++v)
            mesh_dev = std::max(mesh_dev, length(skin.positions()[v] - fit(rest_mesh[v])));
        for (std::size_t i = 0; i < x.size(); ++i) cage_dev = std::max(cage_dev, length(x[i] - fit(rest_particles[i])));
        worst_mesh = std::max(worst_mesh, mesh_dev);
        worst_cage = std::max(worst_cage, cage_dev);
        // The skin stays with its cage: within one spacing of the particles' bounds.
        const Aabb box = world.aabb(body);
        for (Vec3 p : skin.positions())
            for (int a = 0; a < 3; ++a) {
                ASSERT_GE(p[a], box.min[a] - spacing) << "frame " << f;
                ASSERT_LE(p[a], box.max[a] + spacing) << "frame " << f;
            }
    }
    std::printf("largest deviation from the rigidly moved rest shape: mesh %.1f mm, cage %.1f mm\n",
                1e3 * double(worst_mesh), 1e3 * double(worst_cage));
    EXPECT_GT(worst_mesh, 0.01f);
    // The mesh shows the cage's deformation, of the same size.
    EXPECT_GT(worst_mesh, 0.3f * worst_cage);
    EXPECT_LT(worst_mesh, 2.0f * worst_cage);
}

TEST_F(SkinCli, ObjFramesAndGltfOfTheSkinnedMesh) {
    const Mesh mesh = load_mesh(kExamples / "meshes/rounded_box.obj");
    const fs::path out = dir_ / "out", glb = dir_ / "cube.glb";
    ASSERT_EQ(run_cli("run " + (kExamples / "skinned_cube.json").string() + " --out " + out.string() +
                      " --duration 0.5 --obj-every 10 --gltf " + glb.string() + " --quiet"),
              0);

    // Frame 30 of 30: the skinned mesh with its normals, uvs and v/vt/vn faces.
    std::ifstream obj(out / "frames" / "00030.obj");
    ASSERT_TRUE(obj);
    std::size_t v = 0, vt = 0, vn = 0, f = 0, objects = 0;
    std::vector<Vec3> last;
    for (std::string line; std::getline(obj, line);) {
        std::istringstream in(line);
        std::string tag;
        in >> tag;
        if (tag == "v") {
            Vec3 p;
            in >> p.x >> p.y >> p.z;
            last.push_back(p);
            ++v;
        }
        vt += tag == "vt", vn += tag == "vn", objects += tag == "o";
        if (tag == "f") {
            ++f;
            for (int k = 0; k < 3; ++k) {
                std::string corner;
                in >> corner;
                const std::size_t a = std::stoul(corner), b = std::stoul(corner.substr(corner.find('/') + 1)),
                                  c = std::stoul(corner.substr(corner.rfind('/') + 1));
                ASSERT_TRUE(a == b && b == c && a >= 1 && a <= mesh.positions.size()) << line;
            }
        }
    }
    EXPECT_EQ(objects, 1u);
    EXPECT_EQ(v, mesh.positions.size());
    EXPECT_EQ(vt, mesh.positions.size());
    EXPECT_EQ(vn, mesh.positions.size());
    EXPECT_EQ(f, mesh.indices.size() / 3);

    // The glb: the rest mesh, and frames 0, 10, 20, 30 as morph targets; the last is the
    // last OBJ frame.
    const Mesh back = load_mesh(glb);
    EXPECT_EQ(back.positions.size(), mesh.positions.size());
    EXPECT_EQ(back.indices.size(), mesh.indices.size());
    std::ifstream in(glb, std::ios::binary);
    const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_EQ(file.substr(0, 4), "glTF");
    uint32_t json_len, bin_len;
    std::memcpy(&json_len, file.data() + 12, 4);
    const nlohmann::json j = nlohmann::json::parse(file.substr(20, json_len));
    std::memcpy(&bin_len, file.data() + 20 + json_len, 4);
    const std::string bin = file.substr(28 + json_len, bin_len);
    const auto& prim = j["meshes"][0]["primitives"][0];
    ASSERT_EQ(prim["targets"].size(), 4u);
    const std::vector<float> base = read_floats(j, bin, prim["attributes"]["POSITION"].get<int>());
    const std::vector<float> delta = target_delta(j, bin, 3);
    ASSERT_EQ(base.size(), 3 * last.size());
    float worst = 0;
    for (std::size_t i = 0; i < last.size(); ++i)
        for (int c = 0; c < 3; ++c) worst = std::max(worst, std::fabs(base[3 * i + std::size_t(c)] + delta[3 * i + std::size_t(c)] - last[i][c]));
    EXPECT_LT(worst, 1e-4f);  // 16-bit differences: the frame's largest / 32767
    EXPECT_NEAR(read_floats(j, bin, j["animations"][0]["samplers"][0]["input"].get<int>())[1], 10 * 0.0166667f, 1e-5f);
}

TEST_F(SkinCli, UnskinnedBodiesKeepParticlesBesideSkinnedOnes) {
    // A skinned torus and a plain lattice in one OBJ: indices of the second object run on.
    const fs::path scene = dir_ / "two.json";
    std::ofstream(scene) << R"({ "duration": 0.1, "bodies": [
        { "name": "torus", "mesh_cage": { "mesh": ")" << (kExamples / "meshes/torus.obj").string()
                         << R"(", "spacing": 0.1 }, "links": { "neighbourhood": 6 },
          "skin": { "mesh": ")" << (kExamples / "meshes/torus.obj").string() << R"(" } },
        { "name": "block", "lattice": { "min": [2, 0, 0], "max": [2.1, 0.1, 0.1], "spacing": 0.1 },
          "links": { "neighbourhood": 6 } } ] })";
    const fs::path out = dir_ / "out";
    // The meshes are the examples', outside the scene's folder: allowed by name.
    ASSERT_EQ(run_cli("run " + scene.string() + " --out " + out.string() + " --obj-every 3 --quiet --allow-outside " +
                      (kExamples / "meshes").string()),
              0);
    const std::size_t nv = load_mesh(kExamples / "meshes/torus.obj").positions.size();
    std::ifstream obj(out / "frames" / "00006.obj");
    ASSERT_TRUE(obj);
    std::vector<std::string> names;
    std::size_t v = 0, max_line = 0, min_line = SIZE_MAX;
    for (std::string line; std::getline(obj, line);) {
        std::istringstream in(line);
        std::string tag;
        in >> tag;
        if (tag == "o") names.push_back(line.substr(2));
        v += tag == "v";
        if (tag == "l") {
            std::size_t a, b;
            in >> a >> b;
            max_line = std::max({max_line, a, b});
            min_line = std::min({min_line, a, b});
        }
    }
    EXPECT_EQ(names, (std::vector<std::string>{"torus", "block"}));
    EXPECT_EQ(v, nv + 8);
    EXPECT_EQ(min_line, nv + 1);
    EXPECT_EQ(max_line, nv + 8);
}

TEST_F(SkinCli, BadSkinIsBadInputAndWritesNothing) {
    const fs::path scene = dir_ / "bad.json";
    std::ofstream(scene) << R"({ "bodies": [ { "lattice": { "min": [0, 0, 0], "max": [1, 1, 1], "spacing": 0.5 },
                                "skin": { "mesh": "nope.obj", "max_influences": 0 } } ] })";
    const fs::path out = dir_ / "out";
    EXPECT_EQ(run_cli("validate " + scene.string()), 2);
    EXPECT_EQ(run_cli("run " + scene.string() + " --out " + out.string() + " --quiet"), 2);
    EXPECT_FALSE(fs::exists(out));
    // --gltf with no skinned body.
    const fs::path plain = dir_ / "plain.json";
    std::ofstream(plain) << R"({ "bodies": [ { "lattice": { "min": [0, 0, 0], "max": [1, 1, 1], "spacing": 0.5 } } ] })";
    EXPECT_EQ(run_cli("run " + plain.string() + " --out " + out.string() + " --gltf " + (dir_ / "a.glb").string() + " --quiet"), 2);
    EXPECT_FALSE(fs::exists(out));
    EXPECT_FALSE(fs::exists(dir_ / "a.glb"));
}
