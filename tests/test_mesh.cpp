// Mesh loading, generators and export.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <unistd.h>

#include "pbdeform/mesh.h"

namespace {

using namespace pbdeform;
namespace fs = std::filesystem;

// A fresh folder per test, removed afterwards.
class MeshFiles : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() /
               ("pbdeform_mesh_" + std::to_string(::getpid()) + "_" +
                ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::create_directories(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }
    fs::path write(const std::string& name, const std::string& text) {
        const fs::path p = dir_ / name;
        std::ofstream(p, std::ios::binary) << text;
        return p;
    }
    fs::path dir_;
};

// Message of the MeshError that loading path throws ("" when none).
std::string load_error(const fs::path& path) {
    try {
        load_mesh(path);
    } catch (const MeshError& e) {
        return e.what();
    }
    return "";
}

double signed_volume(const Mesh& m) {
    double v = 0;
    for (std::size_t t = 0; t < m.indices.size(); t += 3) {
        const Vec3 a = m.positions[m.indices[t]], b = m.positions[m.indices[t + 1]], c = m.positions[m.indices[t + 2]];
        v += double(dot(a, cross(b, c))) / 6.0;
    }
    return v;
}

// Closed and consistently wound: with vertices welded by exact position, every directed
// edge appears once and its reverse once.
void expect_closed(const Mesh& m) {
    std::map<std::array<float, 3>, uint32_t> weld;
    std::vector<uint32_t> id(m.positions.size());
    for (std::size_t i = 0; i < m.positions.size(); ++i)
        id[i] = weld.try_emplace({m.positions[i].x, m.positions[i].y, m.positions[i].z}, uint32_t(weld.size()))
                    .first->second;
    std::map<std::pair<uint32_t, uint32_t>, int> edges;
    for (std::size_t t = 0; t < m.indices.size(); t += 3)
        for (int e = 0; e < 3; ++e) {
            const uint32_t a = id[m.indices[t + std::size_t(e)]], b = id[m.indices[t + std::size_t((e + 1) % 3)]];
            if (a == b) continue;  // degenerate triangles have no area either
            ++edges[{a, b}];
        }
    int open = 0, doubled = 0;
    for (const auto& [e, count] : edges) {
        if (count != 1) ++doubled;
        if (!edges.count({e.second, e.first})) ++open;
    }
    EXPECT_EQ(open, 0);
    EXPECT_EQ(doubled, 0);
}

void expect_well_formed(const Mesh& m) {
    ASSERT_EQ(m.normals.size(), m.positions.size());
    ASSERT_EQ(m.uvs.size(), 2 * m.positions.size());
    for (Vec3 n : m.normals) ASSERT_NEAR(length(n), 1.0f, 1e-5f);
    for (float u : m.uvs) {
        ASSERT_GE(u, 0.0f);
        ASSERT_LE(u, 1.0f);
    }
    // Each triangle's face normal agrees with its vertices' normals (outward shading).
    for (std::size_t t = 0; t < m.indices.size(); t += 3) {
        const Vec3 a = m.positions[m.indices[t]], b = m.positions[m.indices[t + 1]], c = m.positions[m.indices[t + 2]];
        const Vec3 f = cross(b - a, c - a);
        if (length(f) < 1e-12f) continue;
        for (int k = 0; k < 3; ++k) ASSERT_GT(dot(f, m.normals[m.indices[t + std::size_t(k)]]), 0.0f);
    }
}

TEST(MeshGenerators, RoundedBoxIsClosedAndOutward) {
    const Vec3 h{0.5f, 0.4f, 0.3f};
    const float r = 0.1f;
    const Mesh m = make_rounded_box(h, r, 6);
    expect_closed(m);
    expect_well_formed(m);
    const double ix = h.x - r, iy = h.y - r, iz = h.z - r, pi = 3.141592653589793;
    const double exact = 8 * ix * iy * iz + 8 * r * (ix * iy + iy * iz + iz * ix) + 2 * pi * r * r * (ix + iy + iz) +
                         4.0 / 3.0 * pi * r * r * r;
    EXPECT_NEAR(signed_volume(m), exact, 0.005 * exact);
    for (Vec3 p : m.positions) {
        ASSERT_LE(std::fabs(p.x), h.x + 1e-6f);
        ASSERT_LE(std::fabs(p.y), h.y + 1e-6f);
        ASSERT_LE(std::fabs(p.z), h.z + 1e-6f);
    }
    // Radius 0 (a plain box) and radius = half extent (a sphere-like cube) still work.
    const Mesh box = make_rounded_box({1, 1, 1}, 0, 2);
    expect_closed(box);
    EXPECT_NEAR(signed_volume(box), 8.0, 1e-5);
    const Mesh ball = make_rounded_box({1, 1, 1}, 1, 8);
    expect_closed(ball);
    EXPECT_NEAR(signed_volume(ball), 4.0 / 3.0 * pi, 0.03 * 4.0 / 3.0 * pi);  // inscribed: 1.7% low
    EXPECT_THROW(make_rounded_box({1, 1, 1}, 1.5f, 4), std::invalid_argument);
    EXPECT_THROW(make_rounded_box({1, 1, 1}, 0.1f, 0), std::invalid_argument);
}

TEST(MeshGenerators, TorusIsClosedAndOutward) {
    const Mesh m = make_torus(1.0f, 0.25f, 48, 24);
    expect_closed(m);
    expect_well_formed(m);
    const double pi = 3.141592653589793, exact = 2 * pi * pi * 1.0 * 0.25 * 0.25;
    EXPECT_NEAR(signed_volume(m), exact, 0.02 * exact);  // inscribed polygons: 1.4% low
    EXPECT_THROW(make_torus(0.2f, 0.3f, 8, 8), std::invalid_argument);
}

TEST(MeshGenerators, ComputeNormalsSharedAcrossSeams) {
    Mesh m = make_torus(1.0f, 0.25f, 32, 16);
    const std::vector<Vec3> analytic = m.normals;
    compute_normals(m);
    float worst = 0;
    for (std::size_t i = 0; i < analytic.size(); ++i) worst = std::max(worst, length(m.normals[i] - analytic[i]));
    EXPECT_LT(worst, 0.05f);  // seam vertices included: they share their twin's normal
}

TEST_F(MeshFiles, ObjRoundTrip) {
    const Mesh m = make_rounded_box({0.5f, 0.5f, 0.5f}, 0.1f, 4);
    const fs::path p = dir_ / "box.obj";
    {
        std::ofstream out(p);
        write_obj(out, m, "box");
    }
    const Mesh back = load_mesh(p);
    EXPECT_EQ(back.name, "box");
    ASSERT_EQ(back.indices.size(), m.indices.size());
    ASSERT_EQ(back.positions.size(), m.positions.size());
    for (std::size_t t = 0; t < m.indices.size(); ++t) {
        const uint32_t a = m.indices[t], b = back.indices[t];
        ASSERT_EQ(back.positions[b], m.positions[a]);  // 9 digits: exact
        ASSERT_EQ(back.uvs[2 * b], m.uvs[2 * a]);
        ASSERT_EQ(back.uvs[2 * b + 1], m.uvs[2 * a + 1]);
        ASSERT_LT(length(back.normals[b] - m.normals[a]), 1e-6f);
    }
    // Without normals and uvs: "f a b c" faces, normals computed.
    Mesh bare = m;
    bare.normals.clear();
    bare.uvs.clear();
    std::ostringstream text;
    write_obj(text, bare, "bare");
    EXPECT_NE(text.str().find("\nf 1 2 "), std::string::npos);
    const Mesh bare_back = load_mesh(write("bare.obj", text.str()));
    EXPECT_TRUE(bare_back.uvs.empty());
    ASSERT_EQ(bare_back.normals.size(), bare_back.positions.size());
    for (std::size_t i = 0; i < bare_back.positions.size(); ++i)
        ASSERT_GT(dot(bare_back.normals[i], bare_back.positions[i]), 0.0f);  // outward on a convex shape
}

TEST_F(MeshFiles, ObjQuadsSplitByUvAndComputedNormals) {
    // A cube of quads; 4 of the 24 (position, uv) corners repeat: 20 vertices.
    const std::string cube =
        "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
        "f 1/1 4/2 3/3 2/4\nf 5/1 6/2 7/3 8/4\nf 1/1 2/2 6/3 5/4\n"
        "f 2/1 3/2 7/3 6/4\nf 3/1 4/2 8/3 7/4\nf 4/1 1/2 5/3 8/4\n";
    const Mesh m = load_mesh(write("cube.obj", cube));
    EXPECT_EQ(m.indices.size(), 36u);
    EXPECT_EQ(m.positions.size(), 20u);
    EXPECT_NEAR(signed_volume(m), 8.0, 1e-5);
    for (std::size_t i = 0; i < m.positions.size(); ++i) {
        // Corners are welded by position across the uv splits: their normal points out
        // between the three faces (area weights over the triangles, so not exactly diagonal).
        EXPECT_GT(dot(m.normals[i], normalize(m.positions[i])), 0.9f);
    }
    // Negative (relative) indices.
    const Mesh tri = load_mesh(write("rel.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n"));
    EXPECT_EQ(tri.indices.size(), 3u);
    EXPECT_NEAR(tri.normals[0].z, 1.0f, 1e-6f);
}

TEST_F(MeshFiles, ErrorsNameTheFile) {
    const fs::path missing = dir_ / "missing.obj";
    EXPECT_NE(load_error(missing).find(missing.string() + ": "), std::string::npos);
    EXPECT_NE(load_error(missing).find("no such file"), std::string::npos);

    const fs::path ext = write("mesh.stl", "solid x\n");
    EXPECT_NE(load_error(ext).find(ext.string() + ": unsupported extension"), std::string::npos);

    const fs::path empty = write("points.obj", "v 0 0 0\nv 1 0 0\n");
    EXPECT_NE(load_error(empty).find(empty.string() + ": no triangles"), std::string::npos);

    const fs::path range = write("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    EXPECT_NE(load_error(range).find(range.string() + ": "), std::string::npos);
    EXPECT_NE(load_error(range).find("out of range"), std::string::npos) << load_error(range);

    const fs::path huge = write("huge.obj", "v 0 0 0\nv 1e60 0 0\nv 0 1 0\nf 1 2 3\n");
    EXPECT_NE(load_error(huge).find("non-finite coordinate"), std::string::npos) << load_error(huge);

    const fs::path garbage_gltf = write("bad.gltf", "{ this is not json");
    EXPECT_NE(load_error(garbage_gltf).find(garbage_gltf.string() + ": parse error"), std::string::npos)
        << load_error(garbage_gltf);
    const fs::path garbage_glb = write("bad.glb", "glTF....");
    EXPECT_NE(load_error(garbage_glb).find(garbage_glb.string() + ": parse error"), std::string::npos)
        << load_error(garbage_glb);
}

std::string base64(const std::string& bytes) {
    static const char* abc = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    for (std::size_t i = 0; i < bytes.size(); i += 3) {
        uint32_t v = uint32_t(uint8_t(bytes[i])) << 16;
        if (i + 1 < bytes.size()) v |= uint32_t(uint8_t(bytes[i + 1])) << 8;
        if (i + 2 < bytes.size()) v |= uint32_t(uint8_t(bytes[i + 2]));
        out += abc[(v >> 18) & 63];
        out += abc[(v >> 12) & 63];
        out += i + 1 < bytes.size() ? abc[(v >> 6) & 63] : '=';
        out += i + 2 < bytes.size() ? abc[v & 63] : '=';
    }
    return out;
}

// A hand-written .gltf: two primitives under transformed nodes, one mirrored.
TEST_F(MeshFiles, GltfPrimitivesMergedWithNodeTransforms) {
    const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    const uint16_t idx[3] = {0, 1, 2};
    std::string bin(reinterpret_cast<const char*>(pos), sizeof pos);
    bin.append(reinterpret_cast<const char*>(idx), sizeof idx);
    const std::string gltf = R"({
      "asset": {"version": "2.0"},
      "buffers": [{"byteLength": 42, "uri": "data:application/octet-stream;base64,)" + base64(bin) + R"("}],
      "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
      "accessors": [
        {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]},
        {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}],
      "meshes": [{"name": "tri", "primitives": [{"attributes": {"POSITION": 0}, "indices": 1},
                                               {"attributes": {"POSITION": 0}}]}],
      "nodes": [{"mesh": 0, "translation": [10, 0, 0], "scale": [2, 2, 2]},
                {"children": [2], "scale": [1, 1, -1]}, {"mesh": 0}],
      "scenes": [{"nodes": [0, 1]}], "scene": 0
    })";
    const Mesh m = load_mesh(write("two.gltf", gltf));
    EXPECT_EQ(m.name, "tri");
    ASSERT_EQ(m.positions.size(), 12u);  // 2 nodes x 2 primitives x 3
    ASSERT_EQ(m.indices.size(), 12u);
    EXPECT_EQ(m.positions[1], (Vec3{12, 0, 0}));
    EXPECT_NEAR(m.normals[0].z, 1.0f, 1e-6f);
    // The mirrored node keeps its triangles front-facing along its normals.
    for (std::size_t t = 6; t < 12; t += 3) {
        const Vec3 a = m.positions[m.indices[t]], b = m.positions[m.indices[t + 1]], c = m.positions[m.indices[t + 2]];
        EXPECT_GT(dot(cross(b - a, c - a), m.normals[m.indices[t]]), 0.0f);
    }
}

// Reads accessor `index` of a parsed GLB as floats.
std::vector<float> read_floats(const nlohmann::json& j, const std::string& bin, int index) {
    const auto& acc = j["accessors"][std::size_t(index)];
    const auto& view = j["bufferViews"][acc["bufferView"].get<std::size_t>()];
    const std::size_t comps = acc["type"] == "VEC3" ? 3 : acc["type"] == "VEC2" ? 2 : 1;
    const std::size_t offset = view.value("byteOffset", std::size_t(0)) + acc.value("byteOffset", std::size_t(0));
    std::vector<float> out(acc["count"].get<std::size_t>() * comps);
    std::memcpy(out.data(), bin.data() + offset, out.size() * sizeof(float));
    return out;
}

TEST_F(MeshFiles, GlbMorphAnimationRoundTrip) {
    const Mesh rest = make_torus(1.0f, 0.3f, 24, 12);
    std::vector<std::vector<Vec3>> frames;
    for (int f = 0; f < 5; ++f) {
        std::vector<Vec3> x;
        for (Vec3 p : rest.positions) x.push_back({p.x * (1 + 0.1f * float(f)), p.y + 0.05f * float(f), p.z});
        frames.push_back(x);
    }
    const fs::path p = dir_ / "anim.glb";
    write_glb(p, rest, frames, 30.0f);

    // The loader (tinygltf) reads it back as the rest mesh.
    const Mesh back = load_mesh(p);
    ASSERT_EQ(back.positions.size(), rest.positions.size());
    EXPECT_EQ(back.indices, rest.indices);
    for (std::size_t i = 0; i < rest.positions.size(); ++i) {
        ASSERT_EQ(back.positions[i], rest.positions[i]);
        ASSERT_NEAR(back.uvs[2 * i + 1], rest.uvs[2 * i + 1], 1e-6f);
    }

    // Parsed independently: header, JSON chunk, BIN chunk; rest + target f = frame f.
    std::ifstream in(p, std::ios::binary);
    const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_GE(file.size(), 20u);
    ASSERT_EQ(file.substr(0, 4), "glTF");
    uint32_t json_len, bin_len;
    std::memcpy(&json_len, file.data() + 12, 4);
    const nlohmann::json j = nlohmann::json::parse(file.substr(20, json_len));
    std::memcpy(&bin_len, file.data() + 20 + json_len, 4);
    const std::string bin = file.substr(28 + json_len, bin_len);
    const auto& prim = j["meshes"][0]["primitives"][0];
    const std::vector<float> base = read_floats(j, bin, prim["attributes"]["POSITION"].get<int>());
    ASSERT_EQ(prim["targets"].size(), frames.size());
    for (std::size_t f = 0; f < frames.size(); ++f) {
        const std::vector<float> delta = read_floats(j, bin, prim["targets"][f]["POSITION"].get<int>());
        for (std::size_t i = 0; i < rest.positions.size(); ++i)
            for (int c = 0; c < 3; ++c)
                ASSERT_NEAR(base[3 * i + std::size_t(c)] + delta[3 * i + std::size_t(c)], frames[f][i][c], 1e-6f);
    }
    const auto& sampler = j["animations"][0]["samplers"][0];
    const std::vector<float> times = read_floats(j, bin, sampler["input"].get<int>());
    ASSERT_EQ(times.size(), frames.size());
    EXPECT_NEAR(times[4], 4.0f / 30.0f, 1e-7f);
    // The weights: frames x frames of them, sparse (target f at 1 in key f, 0 elsewhere).
    const auto& weights = j["accessors"][sampler["output"].get<std::size_t>()];
    EXPECT_EQ(weights["count"].get<std::size_t>(), frames.size() * frames.size());
    ASSERT_EQ(weights["sparse"]["count"].get<std::size_t>(), frames.size());
    const auto& index_view = j["bufferViews"][weights["sparse"]["indices"]["bufferView"].get<std::size_t>()];
    std::vector<uint32_t> keys(frames.size());
    std::memcpy(keys.data(), bin.data() + index_view["byteOffset"].get<std::size_t>(), keys.size() * 4);
    for (std::size_t f = 0; f < frames.size(); ++f) EXPECT_EQ(keys[f], f * frames.size() + f);
    EXPECT_EQ(j["animations"][0]["channels"][0]["target"]["path"], "weights");

    EXPECT_THROW(write_glb(dir_ / "bad.glb", rest, {std::vector<Vec3>(3)}, 30.0f), MeshError);
}

}  // namespace
