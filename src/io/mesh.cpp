#include "pbdeform/mesh.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <iterator>
#include <limits>
#include <map>
#include <ostream>
#include <unordered_map>

// The two loaders are compiled here, once. Their code is not ours to keep warning-free.
#pragma GCC diagnostic push
#if defined(__clang__)
#pragma clang diagnostic ignored "-Wunknown-warning-option"  // the GCC-only names below
#endif
#pragma GCC diagnostic ignored "-Wall"
#pragma GCC diagnostic ignored "-Wextra"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wimplicit-fallthrough"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wtype-limits"
#define TINYOBJLOADER_IMPLEMENTATION
#include <tiny_obj_loader.h>
// Geometry only: no image decoding or encoding, so no stb dependency (images are skipped
// by the loader callback below).
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>
#pragma GCC diagnostic pop

namespace pbdeform {

namespace {

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what) {
    throw MeshError(path.string() + ": " + what);
}

// ---- What may be read ----

const MeshReadPolicy kAnywhere{};
thread_local const MeshReadPolicy* g_policy = nullptr;
const MeshReadPolicy& policy() { return g_policy ? *g_policy : kAnywhere; }

// Refuses `path` unless it is a regular file within the policy's size and roots; returns
// its size.
std::uintmax_t check_readable(const std::filesystem::path& path, const MeshReadPolicy& pol) {
    std::error_code ec;
    const auto st = std::filesystem::status(path, ec);
    if (ec || !std::filesystem::exists(st)) fail(path, "no such file");
    if (std::filesystem::is_directory(st)) fail(path, "expected a file, found a directory");
    if (!std::filesystem::is_regular_file(st))
        fail(path, "expected a regular file, found a FIFO, socket or device (which could block or never end)");
    if (!pol.roots.empty() && !path_inside(path, pol.roots)) {
        std::string roots;
        for (const auto& r : pol.roots) roots += (roots.empty() ? "" : ", ") + r.string();
        fail(path, "outside the folders this scene may read (" + roots + ")" + pol.hint);
    }
    const std::uintmax_t size = std::filesystem::file_size(path, ec);
    if (ec) fail(path, "cannot read the file: " + ec.message());
    if (size > pol.max_file_bytes)
        fail(path, "file too large: " + std::to_string(size) + " bytes (at most " + std::to_string(pol.max_file_bytes) +
                       " for a mesh or one of its buffers)");
    return size;
}

// The whole file, checked first: a 20 GB sparse buffer is refused, never allocated.
std::string read_checked(const std::filesystem::path& path, const MeshReadPolicy& pol) {
    const std::uintmax_t size = check_readable(path, pol);
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path, "cannot open the file");
    std::string data(static_cast<std::size_t>(size), '\0');
    in.read(data.data(), std::streamsize(size));
    if (std::size_t(in.gcount()) != size) fail(path, "cannot read the file (it changed while read)");
    return data;
}

// %XX escapes of a URI decoded (as tinygltf does before opening it).
std::string uri_decode(const std::string& uri) {
    std::string out;
    for (std::size_t i = 0; i < uri.size(); ++i) {
        if (uri[i] == '%' && i + 2 < uri.size() && std::isxdigit(static_cast<unsigned char>(uri[i + 1])) &&
            std::isxdigit(static_cast<unsigned char>(uri[i + 2]))) {
            out += char(std::stoi(uri.substr(i + 1, 2), nullptr, 16));
            i += 2;
        } else {
            out += uri[i];
        }
    }
    return out;
}

// Checks what every loader promises: triangles, indices in range, finite numbers.
void validate(const std::filesystem::path& path, const Mesh& mesh) {
    if (mesh.indices.empty()) fail(path, "no triangles");
    if (mesh.indices.size() % 3 != 0) fail(path, "index count is not a multiple of 3");
    for (uint32_t i : mesh.indices)
        if (i >= mesh.positions.size())
            fail(path, "vertex index " + std::to_string(i) + " out of range (" +
                           std::to_string(mesh.positions.size()) + " vertices)");
    for (std::size_t i = 0; i < mesh.positions.size(); ++i)
        if (!is_finite(mesh.positions[i])) fail(path, "non-finite coordinate at vertex " + std::to_string(i));
    for (std::size_t i = 0; i < mesh.normals.size(); ++i)
        if (!is_finite(mesh.normals[i])) fail(path, "non-finite normal at vertex " + std::to_string(i));
    for (std::size_t i = 0; i < mesh.uvs.size(); ++i)
        if (!std::isfinite(mesh.uvs[i])) fail(path, "non-finite uv at vertex " + std::to_string(i / 2));
}

// The unit vector along (x, y, z), in double so that float coordinates of any finite size
// neither overflow (1e20 squared is inf in float) nor underflow; zero when there is none.
Vec3 unit_or_zero(double x, double y, double z) {
    const double l = std::sqrt(x * x + y * y + z * z);
    if (!(l > 0) || !std::isfinite(l)) return {};
    return {static_cast<float>(x / l), static_cast<float>(y / l), static_cast<float>(z / l)};
}

// Normals as loaded may be unnormalised; a zero one is recomputed with the rest.
bool normalise_normals(Mesh& mesh) {
    bool all_good = true;
    for (Vec3& n : mesh.normals) {
        n = unit_or_zero(n.x, n.y, n.z);
        all_good = all_good && n != Vec3{};
    }
    return all_good;
}

struct TripleHash {
    std::size_t operator()(const std::array<int, 3>& k) const noexcept {
        uint64_t h = static_cast<uint32_t>(k[0]);
        h = h * 0x9E3779B97F4A7C15ull ^ static_cast<uint32_t>(k[1]);
        h = h * 0x9E3779B97F4A7C15ull ^ static_cast<uint32_t>(k[2]);
        return static_cast<std::size_t>(h ^ (h >> 29));
    }
};

// tinyobj's triangulation of a polygon takes time quadratic in its corners (a 250k-corner
// face took 90 s): larger faces are refused, with their line, before it sees them.
constexpr std::size_t kMaxFaceCorners = 16384;

void check_face_sizes(const std::filesystem::path& path, const std::string& text) {
    std::size_t line = 1;
    for (std::size_t i = 0; i < text.size();) {
        std::size_t end = text.find('\n', i);
        if (end == std::string::npos) end = text.size();
        std::size_t k = i;
        while (k < end && (text[k] == ' ' || text[k] == '\t')) ++k;
        if (k + 1 < end && text[k] == 'f' && (text[k + 1] == ' ' || text[k + 1] == '\t')) {
            std::size_t corners = 0;
            bool in_token = false;
            for (std::size_t c = k + 1; c < end; ++c) {
                const bool space = text[c] == ' ' || text[c] == '\t' || text[c] == '\r';
                if (!space && !in_token) ++corners;
                in_token = !space;
            }
            if (corners > kMaxFaceCorners)
                fail(path, "line " + std::to_string(line) + ": a face of " + std::to_string(corners) +
                               " corners (at most " + std::to_string(kMaxFaceCorners) + ")");
        }
        i = end + 1;
        ++line;
    }
}

Mesh load_obj(const std::filesystem::path& path, const std::string& text) {
    check_face_sizes(path, text);
    tinyobj::ObjReaderConfig config;
    config.triangulate = true;
    config.vertex_color = false;
    tinyobj::ObjReader reader;
    // Materials are not used: no .mtl is read.
    if (!reader.ParseFromString(text, std::string(), config)) {
        std::string err = reader.Error();
        while (!err.empty() && (err.back() == '\n' || err.back() == '\r')) err.pop_back();
        fail(path, "parse error: " + (err.empty() ? std::string("unreadable OBJ") : err));
    }
    const tinyobj::attrib_t& attrib = reader.GetAttrib();
    const auto& shapes = reader.GetShapes();
    const int vertex_count = static_cast<int>(attrib.vertices.size() / 3);
    const int normal_count = static_cast<int>(attrib.normals.size() / 3);
    const int uv_count = static_cast<int>(attrib.texcoords.size() / 2);

    // Normals are kept only if every face corner has one; uvs if any does (others get 0).
    bool all_normals = true, any_uv = false;
    for (const auto& shape : shapes)
        for (const auto& idx : shape.mesh.indices) {
            all_normals = all_normals && idx.normal_index >= 0;
            any_uv = any_uv || idx.texcoord_index >= 0;
        }

    Mesh mesh;
    mesh.name = path.stem().string();
    for (const auto& shape : shapes)
        if (!shape.name.empty() && !shape.mesh.indices.empty()) {
            mesh.name = shape.name;
            break;
        }
    std::unordered_map<std::array<int, 3>, uint32_t, TripleHash> vertex_of;
    auto vertex = [&](const tinyobj::index_t& idx) -> uint32_t {
        if (idx.vertex_index < 0 || idx.vertex_index >= vertex_count)
            fail(path, "vertex index " + std::to_string(idx.vertex_index + 1) + " out of range (" +
                           std::to_string(vertex_count) + " vertices)");
        const int n = all_normals ? idx.normal_index : -1;
        const int t = any_uv ? idx.texcoord_index : -1;
        if (n >= normal_count) fail(path, "normal index " + std::to_string(n + 1) + " out of range");
        if (t >= uv_count) fail(path, "texture coordinate index " + std::to_string(t + 1) + " out of range");
        const std::array<int, 3> key{idx.vertex_index, n, t};
        auto [it, inserted] = vertex_of.try_emplace(key, static_cast<uint32_t>(mesh.positions.size()));
        if (inserted) {
            const float* v = &attrib.vertices[3 * std::size_t(idx.vertex_index)];
            mesh.positions.push_back({v[0], v[1], v[2]});
            if (all_normals) {
                const float* nn = &attrib.normals[3 * std::size_t(n)];
                mesh.normals.push_back({nn[0], nn[1], nn[2]});
            }
            if (any_uv) {
                mesh.uvs.push_back(t >= 0 ? attrib.texcoords[2 * std::size_t(t)] : 0.0f);
                mesh.uvs.push_back(t >= 0 ? attrib.texcoords[2 * std::size_t(t) + 1] : 0.0f);
            }
        }
        return it->second;
    };
    for (const auto& shape : shapes) {
        std::size_t offset = 0;
        for (unsigned char corners : shape.mesh.num_face_vertices) {
            // Triangulated already; a fan covers whatever the triangulator left as is.
            for (unsigned c = 2; c < corners; ++c) {
                mesh.indices.push_back(vertex(shape.mesh.indices[offset]));
                mesh.indices.push_back(vertex(shape.mesh.indices[offset + c - 1]));
                mesh.indices.push_back(vertex(shape.mesh.indices[offset + c]));
            }
            offset += corners;
        }
    }
    return mesh;
}

// ---- glTF ----

// Column-major 4x4, as glTF stores node matrices.
using Mat4 = std::array<double, 16>;
constexpr Mat4 identity4{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

Mat4 mul(const Mat4& a, const Mat4& b) {
    Mat4 r{};
    for (int c = 0; c < 4; ++c)
        for (int row = 0; row < 4; ++row) {
            double s = 0;
            for (int k = 0; k < 4; ++k) s += a[k * 4 + row] * b[c * 4 + k];
            r[c * 4 + row] = s;
        }
    return r;
}

Mat4 local_transform(const tinygltf::Node& node) {
    if (node.matrix.size() == 16) {
        Mat4 m;
        std::copy(node.matrix.begin(), node.matrix.end(), m.begin());
        return m;
    }
    Mat4 t = identity4, r = identity4, s = identity4;
    if (node.translation.size() == 3)
        for (int i = 0; i < 3; ++i) t[12 + i] = node.translation[std::size_t(i)];
    if (node.rotation.size() == 4) {
        const double x = node.rotation[0], y = node.rotation[1], z = node.rotation[2], w = node.rotation[3];
        r = {1 - 2 * (y * y + z * z), 2 * (x * y + w * z),     2 * (x * z - w * y),     0,
             2 * (x * y - w * z),     1 - 2 * (x * x + z * z), 2 * (y * z + w * x),     0,
             2 * (x * z + w * y),     2 * (y * z - w * x),     1 - 2 * (x * x + y * y), 0,
             0, 0, 0, 1};
    }
    if (node.scale.size() == 3)
        for (int i = 0; i < 3; ++i) s[std::size_t(i * 5)] = node.scale[std::size_t(i)];
    return mul(t, mul(r, s));
}

// One accessor's bytes, bounds-checked against its buffer view and buffer.
struct AccessorView {
    const unsigned char* data = nullptr;
    std::size_t stride = 0, count = 0;
    int component_type = 0, components = 0;
    bool normalized = false;

    double component(std::size_t i, int c) const {
        const unsigned char* p = data + i * stride;
        switch (component_type) {
            case TINYGLTF_COMPONENT_TYPE_FLOAT: {
                float f;
                std::memcpy(&f, p + 4 * c, 4);
                return f;
            }
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
                const double v = p[c];
                return normalized ? v / 255.0 : v;
            }
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
                uint16_t v;
                std::memcpy(&v, p + 2 * c, 2);
                return normalized ? v / 65535.0 : v;
            }
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
                uint32_t v;
                std::memcpy(&v, p + 4 * c, 4);
                return v;
            }
            case TINYGLTF_COMPONENT_TYPE_BYTE: {
                const double v = static_cast<int8_t>(p[c]);
                return normalized ? std::max(v / 127.0, -1.0) : v;
            }
            case TINYGLTF_COMPONENT_TYPE_SHORT: {
                int16_t v;
                std::memcpy(&v, p + 2 * c, 2);
                return normalized ? std::max(v / 32767.0, -1.0) : v;
            }
            default:
                return 0;
        }
    }
};

AccessorView view_of(const std::filesystem::path& path, const tinygltf::Model& model, int index,
                     const std::string& what, std::initializer_list<int> allowed_types, int components) {
    if (index < 0 || std::size_t(index) >= model.accessors.size())
        fail(path, what + ": accessor " + std::to_string(index) + " out of range");
    const tinygltf::Accessor& acc = model.accessors[std::size_t(index)];
    if (acc.sparse.isSparse) fail(path, what + ": sparse accessors are not supported");
    if (std::find(allowed_types.begin(), allowed_types.end(), acc.componentType) == allowed_types.end())
        fail(path, what + ": unsupported component type " + std::to_string(acc.componentType));
    const int actual_components = tinygltf::GetNumComponentsInType(static_cast<uint32_t>(acc.type));
    if (actual_components != components)
        fail(path, what + ": expected " + std::to_string(components) + " components, found " +
                       std::to_string(actual_components));
    if (acc.bufferView < 0 || std::size_t(acc.bufferView) >= model.bufferViews.size())
        fail(path, what + ": buffer view out of range");
    const tinygltf::BufferView& bv = model.bufferViews[std::size_t(acc.bufferView)];
    if (bv.buffer < 0 || std::size_t(bv.buffer) >= model.buffers.size()) fail(path, what + ": buffer out of range");
    const tinygltf::Buffer& buffer = model.buffers[std::size_t(bv.buffer)];
    const std::size_t element = std::size_t(tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(acc.componentType))) *
                                std::size_t(components);
    AccessorView v;
    v.stride = bv.byteStride ? bv.byteStride : element;
    v.count = acc.count;
    v.component_type = acc.componentType;
    v.components = components;
    v.normalized = acc.normalized;
    // Written so nothing overflows: count, offsets and lengths come from the file, and a
    // huge count made stride * (count - 1) wrap around and pass the check.
    const std::size_t size = buffer.data.size();
    bool fits = bv.byteOffset <= size && bv.byteLength <= size - bv.byteOffset && acc.byteOffset <= bv.byteLength;
    if (fits && v.count > 0) {
        const std::size_t room = bv.byteLength - acc.byteOffset;
        fits = element <= room && v.count - 1 <= (room - element) / v.stride;
    }
    if (!fits) fail(path, what + ": accessor runs past the end of its buffer");
    v.data = buffer.data.data() + bv.byteOffset + acc.byteOffset;
    return v;
}

bool ignore_image(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
    return true;
}

struct GltfPrimitive {
    const tinygltf::Primitive* primitive;
    Mat4 transform;
};

// A node is taken once: glTF nodes form disjoint trees, and a file whose nodes list a child
// twice or in a cycle would otherwise be walked exponentially often.
void collect(const tinygltf::Model& model, int node_index, const Mat4& parent, std::vector<GltfPrimitive>& out,
             int depth, std::vector<bool>& seen) {
    if (node_index < 0 || std::size_t(node_index) >= model.nodes.size() || depth > 256) return;
    if (seen[std::size_t(node_index)]) return;
    seen[std::size_t(node_index)] = true;
    const tinygltf::Node& node = model.nodes[std::size_t(node_index)];
    const Mat4 world = mul(parent, local_transform(node));
    if (node.mesh >= 0 && std::size_t(node.mesh) < model.meshes.size())
        for (const auto& p : model.meshes[std::size_t(node.mesh)].primitives) out.push_back({&p, world});
    for (int child : node.children) collect(model, child, world, out, depth + 1, seen);
}

// tinygltf's file access, through the read policy. Its own ExpandFilePath ran wordexp on
// the URI (a shell's expansion of whatever the file holds); here a path is only a path.
struct GltfFiles {
    const MeshReadPolicy* policy;
    std::string refused;  // the policy's message, when it refused a file
};
bool gltf_file_exists(const std::string& abs_filename, void* user) {
    (void)user;
    std::error_code ec;
    return std::filesystem::exists(abs_filename, ec);
}
std::string gltf_expand(const std::string& path, void*) { return path; }
bool gltf_read(std::vector<unsigned char>* out, std::string* err, const std::string& file, void* user) {
    auto* files = static_cast<GltfFiles*>(user);
    try {
        const std::string data = read_checked(file, *files->policy);
        out->assign(data.begin(), data.end());
        return true;
    } catch (const MeshError& e) {
        if (files->refused.empty()) files->refused = e.what();
        if (err) *err += e.what();
        return false;
    }
}
bool gltf_write(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
    if (err) *err += "the loader writes no files";
    return false;
}

// Every external URI of the file (buffers and images), checked against the policy's roots
// before tinygltf opens any: an absolute one, or one with "..", or through a symlink, that
// lands outside is refused by name (tinygltf joined an absolute URI onto the folder, or read
// it as it was when the folder was "").
void check_uris(const std::filesystem::path& path, bool binary, const std::string& data, const MeshReadPolicy& pol) {
    if (pol.roots.empty()) return;
    std::string_view text = data;
    if (binary) {
        std::uint32_t length = 0;
        if (data.size() < 20) return;
        std::memcpy(&length, data.data() + 12, 4);
        if (length > data.size() - 20) return;
        text = std::string_view(data).substr(20, length);
    }
    const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (!j.is_object()) return;  // tinygltf reports it
    for (const char* kind : {"buffers", "images"}) {
        const auto list = j.find(kind);
        if (list == j.end() || !list->is_array()) continue;
        for (const auto& entry : *list) {
            if (!entry.is_object() || !entry.contains("uri") || !entry["uri"].is_string()) continue;
            const std::string uri = entry["uri"].get<std::string>();
            if (uri.empty() || uri.rfind("data:", 0) == 0) continue;
            const std::filesystem::path where = path.parent_path() / std::filesystem::path(uri_decode(uri));
            if (!path_inside(where, pol.roots))
                fail(where, std::string(kind) == "buffers" ? "outside the folders this scene may read" + pol.hint
                                                           : "image outside the folders this scene may read" + pol.hint);
        }
    }
}

// The name a node goes by: its own, or "node<index>" when it has none.
std::string node_label(const tinygltf::Model& model, std::size_t index) {
    const std::string& n = model.nodes[index].name;
    return n.empty() ? "node" + std::to_string(index) : n;
}

// Nodes of the default scene (depth first, each once) that hold a mesh.
void mesh_nodes(const tinygltf::Model& model, int node_index, int depth, std::vector<bool>& seen, std::vector<std::size_t>& out) {
    if (node_index < 0 || std::size_t(node_index) >= model.nodes.size() || depth > 256 || seen[std::size_t(node_index)]) return;
    seen[std::size_t(node_index)] = true;
    const tinygltf::Node& node = model.nodes[std::size_t(node_index)];
    if (node.mesh >= 0 && std::size_t(node.mesh) < model.meshes.size()) out.push_back(std::size_t(node_index));
    for (int child : node.children) mesh_nodes(model, child, depth + 1, seen, out);
}

// Like collect, from the scene's roots, but only the subtree of the node labelled `want` (with
// its transform from the root) contributes primitives. Returns whether that node was found.
bool collect_named(const tinygltf::Model& model, int node_index, const Mat4& parent, std::string_view want, bool inside,
                   std::vector<GltfPrimitive>& out, int depth, std::vector<bool>& seen) {
    if (node_index < 0 || std::size_t(node_index) >= model.nodes.size() || depth > 256) return false;
    if (seen[std::size_t(node_index)]) return false;
    seen[std::size_t(node_index)] = true;
    const tinygltf::Node& node = model.nodes[std::size_t(node_index)];
    const Mat4 world = mul(parent, local_transform(node));
    const bool here = inside || node_label(model, std::size_t(node_index)) == want;
    bool found = here && !inside;
    if (here && node.mesh >= 0 && std::size_t(node.mesh) < model.meshes.size())
        for (const auto& p : model.meshes[std::size_t(node.mesh)].primitives) out.push_back({&p, world});
    for (int child : node.children) found = collect_named(model, child, world, want, here, out, depth + 1, seen) || found;
    return found;
}

void parse_gltf(const std::filesystem::path& path, bool binary, const std::string& data, tinygltf::Model& model) {
    check_uris(path, binary, data, policy());
    tinygltf::TinyGLTF loader;
    loader.SetImageLoader(&ignore_image, nullptr);
    GltfFiles files{&policy(), {}};
    loader.SetFsCallbacks({&gltf_file_exists, &gltf_expand, &gltf_read, &gltf_write, &files});
    std::string err, warn;
    // External buffers are found beside the file, as tinygltf's own file loaders do.
    const std::string base_dir = path.parent_path().string();
    const auto length = static_cast<unsigned int>(data.size());  // < 4 GiB: checked by the caller
    const bool ok = binary ? loader.LoadBinaryFromMemory(&model, &err, &warn,
                                                         reinterpret_cast<const unsigned char*>(data.data()), length, base_dir)
                           : loader.LoadASCIIFromString(&model, &err, &warn, data.data(), length, base_dir);
    if (!files.refused.empty()) throw MeshError(files.refused);
    if (!ok) {
        while (!err.empty() && (err.back() == '\n' || err.back() == '\r')) err.pop_back();
        fail(path, "parse error: " + (err.empty() ? std::string("unreadable glTF") : err));
    }
}

std::vector<std::size_t> scene_mesh_nodes(const tinygltf::Model& model) {
    std::vector<std::size_t> out;
    std::vector<bool> seen(model.nodes.size(), false);
    const std::size_t scene = model.defaultScene >= 0 ? std::size_t(model.defaultScene) : 0;
    if (scene < model.scenes.size())
        for (int root : model.scenes[scene].nodes) mesh_nodes(model, root, 0, seen, out);
    return out;
}

Mesh load_gltf(const std::filesystem::path& path, bool binary, const std::string& data, std::string_view node) {
    tinygltf::Model model;
    parse_gltf(path, binary, data, model);
    std::vector<GltfPrimitive> prims;
    if (!node.empty()) {
        std::vector<bool> seen(model.nodes.size(), false);
        bool found = false;
        const std::size_t scene = model.defaultScene >= 0 ? std::size_t(model.defaultScene) : 0;
        if (scene < model.scenes.size())
            for (int root : model.scenes[scene].nodes)
                found = collect_named(model, root, identity4, node, false, prims, 0, seen) || found;
        if (!found) {
            std::string names;
            for (std::size_t i : scene_mesh_nodes(model)) names += (names.empty() ? "" : ", ") + ("'" + node_label(model, i) + "'");
            fail(path, "no node named '" + std::string(node) + "' in the default scene (nodes with meshes: " +
                           (names.empty() ? std::string("none") : names) + ")");
        }
    } else if (!model.scenes.empty()) {
        const std::size_t scene = model.defaultScene >= 0 ? std::size_t(model.defaultScene) : 0;
        std::vector<bool> seen(model.nodes.size(), false);
        if (scene < model.scenes.size())
            for (int root : model.scenes[scene].nodes) collect(model, root, identity4, prims, 0, seen);
    } else {
        for (const auto& m : model.meshes)
            for (const auto& p : m.primitives) prims.push_back({&p, identity4});
    }

    Mesh mesh;
    mesh.name = path.stem().string();
    if (!model.meshes.empty() && !model.meshes.front().name.empty()) mesh.name = model.meshes.front().name;
    bool all_normals = true, any_uv = false;
    for (const auto& gp : prims) {
        const auto& attrs = gp.primitive->attributes;
        all_normals = all_normals && attrs.count("NORMAL");
        any_uv = any_uv || attrs.count("TEXCOORD_0");
    }
    for (const auto& gp : prims) {
        const tinygltf::Primitive& prim = *gp.primitive;
        const int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
        if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN)
            continue;  // points and lines have no surface to skin
        const auto pos_it = prim.attributes.find("POSITION");
        if (pos_it == prim.attributes.end()) fail(path, "primitive without POSITION");
        const AccessorView pos = view_of(path, model, pos_it->second, "POSITION", {TINYGLTF_COMPONENT_TYPE_FLOAT}, 3);
        const Mat4& m = gp.transform;
        // Normals go through the cofactor matrix (the inverse transpose up to det).
        const double c00 = m[5] * m[10] - m[9] * m[6], c01 = m[9] * m[2] - m[1] * m[10], c02 = m[1] * m[6] - m[5] * m[2];
        const double c10 = m[8] * m[6] - m[4] * m[10], c11 = m[0] * m[10] - m[8] * m[2], c12 = m[4] * m[2] - m[0] * m[6];
        const double c20 = m[4] * m[9] - m[8] * m[5], c21 = m[8] * m[1] - m[0] * m[9], c22 = m[0] * m[5] - m[4] * m[1];
        const double det = m[0] * c00 + m[4] * c01 + m[8] * c02;
        const double sign = det < 0 ? -1.0 : 1.0;

        const std::size_t base = mesh.positions.size();
        if (base + pos.count > std::numeric_limits<uint32_t>::max()) fail(path, "too many vertices");
        for (std::size_t i = 0; i < pos.count; ++i) {
            const double x = pos.component(i, 0), y = pos.component(i, 1), z = pos.component(i, 2);
            mesh.positions.push_back({static_cast<float>(m[0] * x + m[4] * y + m[8] * z + m[12]),
                                      static_cast<float>(m[1] * x + m[5] * y + m[9] * z + m[13]),
                                      static_cast<float>(m[2] * x + m[6] * y + m[10] * z + m[14])});
        }
        if (all_normals) {
            const AccessorView nrm =
                view_of(path, model, prim.attributes.at("NORMAL"), "NORMAL", {TINYGLTF_COMPONENT_TYPE_FLOAT}, 3);
            if (nrm.count != pos.count) fail(path, "NORMAL and POSITION counts differ");
            for (std::size_t i = 0; i < nrm.count; ++i) {
                const double x = nrm.component(i, 0), y = nrm.component(i, 1), z = nrm.component(i, 2);
                // Columns of the cofactor matrix: row r of the result is sum_k C[r][k] n_k.
                mesh.normals.push_back({static_cast<float>(sign * (c00 * x + c10 * y + c20 * z)),
                                        static_cast<float>(sign * (c01 * x + c11 * y + c21 * z)),
                                        static_cast<float>(sign * (c02 * x + c12 * y + c22 * z))});
            }
        }
        if (any_uv) {
            const auto uv_it = prim.attributes.find("TEXCOORD_0");
            if (uv_it == prim.attributes.end()) {
                mesh.uvs.insert(mesh.uvs.end(), 2 * pos.count, 0.0f);
            } else {
                const AccessorView uv = view_of(path, model, uv_it->second, "TEXCOORD_0",
                                                {TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                                                 TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT},
                                                2);
                if (uv.count != pos.count) fail(path, "TEXCOORD_0 and POSITION counts differ");
                for (std::size_t i = 0; i < uv.count; ++i) {
                    mesh.uvs.push_back(static_cast<float>(uv.component(i, 0)));
                    mesh.uvs.push_back(static_cast<float>(1.0 - uv.component(i, 1)));  // glTF v points down
                }
            }
        }

        std::vector<uint32_t> list;
        if (prim.indices >= 0) {
            const AccessorView idx = view_of(path, model, prim.indices, "indices",
                                             {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                                              TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT},
                                             1);
            list.reserve(idx.count);
            for (std::size_t i = 0; i < idx.count; ++i) {
                const double v = idx.component(i, 0);
                if (v >= double(pos.count))
                    fail(path, "vertex index " + std::to_string(uint64_t(v)) + " out of range (" +
                                   std::to_string(pos.count) + " vertices)");
                list.push_back(static_cast<uint32_t>(v));
            }
        } else {
            for (std::size_t i = 0; i < pos.count; ++i) list.push_back(static_cast<uint32_t>(i));
        }
        auto triangle = [&](uint32_t a, uint32_t b, uint32_t c) {
            if (det < 0) std::swap(b, c);  // a mirroring transform turns the winding over
            mesh.indices.push_back(static_cast<uint32_t>(base) + a);
            mesh.indices.push_back(static_cast<uint32_t>(base) + b);
            mesh.indices.push_back(static_cast<uint32_t>(base) + c);
        };
        if (mode == TINYGLTF_MODE_TRIANGLES) {
            for (std::size_t i = 0; i + 2 < list.size(); i += 3) triangle(list[i], list[i + 1], list[i + 2]);
        } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
            for (std::size_t i = 0; i + 2 < list.size(); ++i) {
                if (i % 2 == 0) triangle(list[i], list[i + 1], list[i + 2]);
                else triangle(list[i + 1], list[i], list[i + 2]);
            }
        } else {
            for (std::size_t i = 1; i + 1 < list.size(); ++i) triangle(list[0], list[i], list[i + 1]);
        }
    }
    return mesh;
}

}  // namespace

ScopedMeshReadPolicy::ScopedMeshReadPolicy(MeshReadPolicy p) : policy_(std::move(p)), previous_(g_policy) {
    for (auto& r : policy_.roots) {
        std::error_code ec;
        auto c = std::filesystem::weakly_canonical(std::filesystem::absolute(r, ec), ec);
        if (!ec) r = c;
    }
    g_policy = &policy_;
}
ScopedMeshReadPolicy::~ScopedMeshReadPolicy() { g_policy = previous_; }

bool path_inside(const std::filesystem::path& path, const std::vector<std::filesystem::path>& roots) {
    std::error_code ec;
    // Symlinks followed and ".." resolved: what would be opened.
    const auto target = std::filesystem::weakly_canonical(std::filesystem::absolute(path, ec), ec);
    if (ec) return false;
    for (const auto& root : roots) {
        std::error_code rec;
        const auto r = std::filesystem::weakly_canonical(std::filesystem::absolute(root, rec), rec);
        if (rec) continue;
        auto ri = r.begin(), ti = target.begin();
        for (; ri != r.end() && ti != target.end() && *ri == *ti; ++ri, ++ti) {}
        // A root ending in a separator has an empty last element.
        while (ri != r.end() && ri->empty()) ++ri;
        if (ri == r.end()) return true;
    }
    return false;
}

Mesh load_mesh(const std::filesystem::path& path, std::string_view node) {
    const std::string data = read_checked(path, policy());
    return load_mesh_from_memory(data, path.extension().string(), path, node);
}

std::vector<std::string> mesh_node_names(const std::filesystem::path& path) {
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (ext != ".gltf" && ext != ".glb") return {};
    const std::string data = read_checked(path, policy());
    if (data.size() >= std::numeric_limits<unsigned int>::max()) fail(path, "file too large (4 GiB or more)");
    tinygltf::Model model;
    parse_gltf(path, ext == ".glb", data, model);
    std::vector<std::string> out;
    for (std::size_t i : scene_mesh_nodes(model)) out.push_back(node_label(model, i));
    return out;
}

Mesh load_mesh_from_memory(std::string_view data, std::string_view format, const std::filesystem::path& label, std::string_view node) {
    std::string ext(format);
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    const std::filesystem::path& path = label;
    if (data.size() >= std::numeric_limits<unsigned int>::max()) fail(path, "file too large (4 GiB or more)");
    const std::string text(data);
    Mesh mesh;
    if (!node.empty() && ext == ".obj") fail(path, "an OBJ file has no nodes to select '" + std::string(node) + "' from");
    if (ext == ".obj") mesh = load_obj(path, text);
    else if (ext == ".gltf") mesh = load_gltf(path, false, text, node);
    else if (ext == ".glb") mesh = load_gltf(path, true, text, node);
    else fail(path, "unsupported extension '" + ext + "' (expected .obj, .gltf or .glb)");
    validate(path, mesh);
    if (mesh.normals.empty() || !normalise_normals(mesh)) compute_normals(mesh);
    return mesh;
}

void compute_normals(Mesh& mesh) {
    const std::size_t n = mesh.positions.size();
    // Group vertices by exact position (adding 0 makes -0 and +0 one key).
    std::vector<uint32_t> group(n);
    std::unordered_map<std::array<int, 3>, uint32_t, TripleHash> group_of;
    group_of.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
        const Vec3 p = mesh.positions[i];
        const std::array<int, 3> key{std::bit_cast<int>(p.x + 0.0f), std::bit_cast<int>(p.y + 0.0f),
                                     std::bit_cast<int>(p.z + 0.0f)};
        group[i] = group_of.try_emplace(key, static_cast<uint32_t>(group_of.size())).first->second;
    }
    // In double: with coordinates of 1e19 and more the float cross product overflowed to inf
    // and gave NaN normals (found by fuzz_obj).
    std::vector<std::array<double, 3>> sum(group_of.size(), {0, 0, 0});
    for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
        const uint32_t a = mesh.indices[t], b = mesh.indices[t + 1], c = mesh.indices[t + 2];
        if (a >= n || b >= n || c >= n) continue;
        double u[3], w[3];
        for (int k = 0; k < 3; ++k) {
            u[k] = double(mesh.positions[b][k]) - double(mesh.positions[a][k]);
            w[k] = double(mesh.positions[c][k]) - double(mesh.positions[a][k]);
        }
        // |cross| is twice the area: the weighting comes for free.
        const double face[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
        for (uint32_t v : {a, b, c})
            for (int k = 0; k < 3; ++k) sum[group[v]][std::size_t(k)] += face[k];
    }
    mesh.normals.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        const auto& s = sum[group[i]];
        const Vec3 u = unit_or_zero(s[0], s[1], s[2]);
        mesh.normals[i] = u == Vec3{} ? Vec3{0, 1, 0} : u;
    }
}

void transform_mesh(Mesh& mesh, const Transform& t) {
    if (t.identity()) return;
    for (Vec3& p : mesh.positions) p = t.apply(p);
    for (Vec3& n : mesh.normals) n = t.apply_normal(n);
}

double enclosed_volume(const Mesh& mesh) {
    double v = 0;
    for (std::size_t k = 0; k + 2 < mesh.indices.size(); k += 3) {
        const Vec3 a = mesh.positions[mesh.indices[k]], b = mesh.positions[mesh.indices[k + 1]], c = mesh.positions[mesh.indices[k + 2]];
        v += (double(a.x) * (double(b.y) * c.z - double(b.z) * c.y) - double(a.y) * (double(b.x) * c.z - double(b.z) * c.x) +
              double(a.z) * (double(b.x) * c.y - double(b.y) * c.x)) / 6;
    }
    return v;
}

void mesh_bounds(const Mesh& mesh, Vec3& lo, Vec3& hi) {
    const float inf = std::numeric_limits<float>::infinity();
    lo = {inf, inf, inf}, hi = {-inf, -inf, -inf};
    for (std::uint32_t i : mesh.indices)
        if (i < mesh.positions.size()) lo = vmin(lo, mesh.positions[i]), hi = vmax(hi, mesh.positions[i]);
}

Mesh make_rounded_box(Vec3 half_extents, float radius, int segments) {
    const float smallest = std::min({half_extents.x, half_extents.y, half_extents.z});
    if (!(smallest > 0) || !is_finite(half_extents))
        throw std::invalid_argument("make_rounded_box: half extents must be positive and finite");
    if (!(radius >= 0) || radius > smallest)
        throw std::invalid_argument("make_rounded_box: radius must be in [0, smallest half extent]");
    if (segments < 1) throw std::invalid_argument("make_rounded_box: segments must be >= 1");

    // Each face takes half of each rounded edge (0 to 45 degrees), so the faces meet on the
    // cube's edges, where both compute the same point.
    const int round_steps = radius > 0 ? (segments + 1) / 2 : 0;
    const float pi = 3.14159265358979f;
    const float arc_step = radius > 0 ? radius * (pi / 2) / float(2 * round_steps) : 0.0f;
    auto samples = [&](float h) {
        const float inner = h - radius;
        const float spacing = arc_step > 0 ? arc_step : 2 * h / float(2 * segments);
        const int flat_steps = inner > 0 ? std::max(1, int(std::lround(2 * inner / spacing))) : 0;
        std::vector<float> s;
        for (int k = 0; k < round_steps; ++k)  // -h .. -inner, uniform in angle
            s.push_back(-inner - radius * std::tan(pi / 4 * float(round_steps - k) / float(round_steps)));
        if (flat_steps == 0) s.push_back(0.0f);  // a full round: the two halves meet in the middle
        for (int k = 0; k <= flat_steps && flat_steps > 0; ++k)
            s.push_back(-inner + 2 * inner * float(k) / float(flat_steps));
        for (int k = 1; k <= round_steps; ++k)
            s.push_back(inner + radius * std::tan(pi / 4 * float(k) / float(round_steps)));
        // The ends are exactly +-h, so neighbouring faces agree bit for bit.
        s.front() = -h;
        s.back() = h;
        return s;
    };
    struct Face {
        int n, t, b;
        float sign;
    };
    // (t x b) = sign * e_n: counter-clockwise seen from outside.
    const Face faces[6] = {{0, 1, 2, 1}, {0, 2, 1, -1}, {1, 2, 0, 1}, {1, 0, 2, -1}, {2, 0, 1, 1}, {2, 1, 0, -1}};
    const Vec3 inner{half_extents.x - radius, half_extents.y - radius, half_extents.z - radius};

    Mesh mesh;
    mesh.name = "rounded_box";
    for (const Face& f : faces) {
        const std::vector<float> st = samples(half_extents[f.t]);
        const std::vector<float> sb = samples(half_extents[f.b]);
        const uint32_t base = static_cast<uint32_t>(mesh.positions.size());
        for (std::size_t j = 0; j < sb.size(); ++j)
            for (std::size_t i = 0; i < st.size(); ++i) {
                Vec3 p;
                p[f.n] = f.sign * half_extents[f.n];
                p[f.t] = st[i];
                p[f.b] = sb[j];
                const Vec3 core{std::clamp(p.x, -inner.x, inner.x), std::clamp(p.y, -inner.y, inner.y),
                                std::clamp(p.z, -inner.z, inner.z)};
                Vec3 normal = normalize(p - core);
                if (normal == Vec3{}) normal[f.n] = f.sign;  // radius 0: the face's normal
                mesh.positions.push_back(core + radius * normal);
                mesh.normals.push_back(normal);
                // (t, b) is right-handed seen from outside, so no chart is mirrored.
                mesh.uvs.push_back((st[i] + half_extents[f.t]) / (2 * half_extents[f.t]));
                mesh.uvs.push_back((sb[j] + half_extents[f.b]) / (2 * half_extents[f.b]));
            }
        const uint32_t row = static_cast<uint32_t>(st.size());
        for (uint32_t j = 0; j + 1 < sb.size(); ++j)
            for (uint32_t i = 0; i + 1 < row; ++i) {
                const uint32_t a = base + j * row + i, b = a + 1, c = a + row + 1, d = a + row;
                mesh.indices.insert(mesh.indices.end(), {a, b, c, a, c, d});
            }
    }
    return mesh;
}

Mesh make_torus(float major, float minor, int major_segments, int minor_segments) {
    if (!(minor > 0) || !(major > minor) || !std::isfinite(major))
        throw std::invalid_argument("make_torus: need 0 < minor < major");
    if (major_segments < 3 || minor_segments < 3)
        throw std::invalid_argument("make_torus: need at least 3 segments each way");
    const double two_pi = 6.283185307179586;
    Mesh mesh;
    mesh.name = "torus";
    const int ring = minor_segments + 1;
    for (int i = 0; i <= major_segments; ++i) {
        const int ii = i % major_segments;  // the seam repeats ring 0 exactly
        const double theta = two_pi * ii / major_segments;
        const double ct = std::cos(theta), st = std::sin(theta);
        for (int j = 0; j <= minor_segments; ++j) {
            const int jj = j % minor_segments;
            const double phi = two_pi * jj / minor_segments;
            const double cp = std::cos(phi), sp = std::sin(phi);
            const Vec3 normal{float(cp * ct), float(sp), float(cp * st)};
            mesh.positions.push_back({float((major + minor * cp) * ct), float(minor * sp), float((major + minor * cp) * st)});
            mesh.normals.push_back(normalize(normal));
            mesh.uvs.push_back(float(i) / float(major_segments));
            mesh.uvs.push_back(float(j) / float(minor_segments));
        }
    }
    for (int i = 0; i < major_segments; ++i)
        for (int j = 0; j < minor_segments; ++j) {
            const uint32_t a = uint32_t(i * ring + j), b = uint32_t((i + 1) * ring + j);
            const uint32_t c = b + 1, d = a + 1;
            // theta grows from +x towards +z and phi outward then up: (a, d, c) faces outward.
            mesh.indices.insert(mesh.indices.end(), {a, d, c, a, c, b});
        }
    return mesh;
}

std::string obj_name(std::string_view name) {
    if (name.empty()) return "mesh";
    std::string out;
    for (unsigned char c : name) {
        if (c == '\n') out += "\\n";
        else if (c == '\r') out += "\\r";
        else if (c == '\t') out += "\\t";
        else if (c == '\\') out += "\\\\";
        else if (c < 0x20 || c == 0x7f) {
            char hex[8];
            std::snprintf(hex, sizeof hex, "\\x%02x", unsigned(c));
            out += hex;
        } else {
            out += char(c);
        }
    }
    return out;
}

void write_obj(std::ostream& out, const Mesh& mesh, std::string_view object_name) {
    ObjIndices first;
    write_obj(out, mesh, object_name, first);
}

void write_obj(std::ostream& out, const Mesh& mesh, std::string_view object_name, ObjIndices& next) {
    const bool has_normals = mesh.normals.size() == mesh.positions.size() && !mesh.normals.empty();
    const bool has_uvs = mesh.uvs.size() == 2 * mesh.positions.size() && !mesh.uvs.empty();
    const auto old_precision = out.precision(9);  // max_digits10 of float: exact round trip
    out << "o " << obj_name(object_name) << '\n';
    for (const Vec3& p : mesh.positions) out << "v " << p.x << ' ' << p.y << ' ' << p.z << '\n';
    if (has_uvs)
        for (std::size_t i = 0; i < mesh.positions.size(); ++i)
            out << "vt " << mesh.uvs[2 * i] << ' ' << mesh.uvs[2 * i + 1] << '\n';
    if (has_normals)
        for (const Vec3& n : mesh.normals) out << "vn " << n.x << ' ' << n.y << ' ' << n.z << '\n';
    auto corner = [&](uint32_t i) {
        out << next.v + i;
        if (has_uvs && has_normals) out << '/' << next.vt + i << '/' << next.vn + i;
        else if (has_uvs) out << '/' << next.vt + i;
        else if (has_normals) out << "//" << next.vn + i;
    };
    for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
        out << "f ";
        corner(mesh.indices[t]);
        out << ' ';
        corner(mesh.indices[t + 1]);
        out << ' ';
        corner(mesh.indices[t + 2]);
        out << '\n';
    }
    out.precision(old_precision);
    next.v += mesh.positions.size();
    if (has_uvs) next.vt += mesh.positions.size();
    if (has_normals) next.vn += mesh.positions.size();
}

namespace {

constexpr int kFloat = 5126, kUnsignedInt = 5125, kArrayBuffer = 34962, kElementArrayBuffer = 34963;

nlohmann::ordered_json bounds_json(const std::array<float, 3>& v) { return {double(v[0]), double(v[1]), double(v[2])}; }

void bounds_of(std::span<const Vec3> v, std::array<float, 3>& lo, std::array<float, 3>& hi) {
    lo = {INFINITY, INFINITY, INFINITY}, hi = {-INFINITY, -INFINITY, -INFINITY};
    for (const Vec3& p : v)
        for (int c = 0; c < 3; ++c) lo[std::size_t(c)] = std::min(lo[std::size_t(c)], p[c]), hi[std::size_t(c)] = std::max(hi[std::size_t(c)], p[c]);
    if (v.empty()) lo = hi = {0, 0, 0};
}

std::string errno_text() { return std::strerror(errno); }

}  // namespace

GlbWriter::GlbWriter(const std::filesystem::path& label, const std::filesystem::path& scratch, const Mesh& rest,
                     float fps)
    : label_(label), scratch_(scratch), rest_(rest), fps_(fps) {
    const std::size_t n = rest_.positions.size();
    if (n == 0 || rest_.indices.empty()) fail(label_, "nothing to write: the mesh has no triangles");
    if (rest_.indices.size() % 3 != 0) fail(label_, "index count is not a multiple of 3");
    for (uint32_t i : rest_.indices)
        if (i >= n) fail(label_, "vertex index " + std::to_string(i) + " out of range");
    if (!(fps_ > 0 && std::isfinite(fps_))) fail(label_, "fps must be positive");
    if (rest_.normals.size() != n) compute_normals(rest_);
    file_ = std::fopen(scratch_.c_str(), "wb");
    if (!file_) fail(label_, "cannot write: " + errno_text() + " (its scratch file " + scratch_.string() + ")");
    put(rest_.positions.data(), n * sizeof(Vec3));
    put(rest_.normals.data(), n * sizeof(Vec3));
    if (rest_.uvs.size() == 2 * n) {
        std::vector<float> uv(rest_.uvs);
        for (std::size_t i = 1; i < uv.size(); i += 2) uv[i] = 1.0f - uv[i];  // glTF v points down
        put(uv.data(), uv.size() * sizeof(float));
    }
    put(rest_.indices.data(), rest_.indices.size() * sizeof(uint32_t));
    rest_bytes_ = bytes_;
    frame_ = rest_;
    delta_.resize(n);
}

GlbWriter::~GlbWriter() {
    if (file_) std::fclose(file_);
    std::error_code ec;
    if (!scratch_.empty()) std::filesystem::remove(scratch_, ec);
}

void GlbWriter::put(const void* data, std::size_t bytes) {
    static_assert(sizeof(Vec3) == 12);
    if (bytes && std::fwrite(data, 1, bytes, file_) != bytes)
        fail(label_, "cannot write: " + errno_text() + " (its scratch file " + scratch_.string() + ")");
    bytes_ += bytes;
}

void GlbWriter::add_frame(std::span<const Vec3> positions) {
    const std::size_t n = rest_.positions.size();
    if (positions.size() != n)
        fail(label_, "frame " + std::to_string(targets_.size()) + " has " + std::to_string(positions.size()) +
                         " positions, the mesh " + std::to_string(n));
    if (targets_.size() >= kMaxFrames)
        fail(label_, "more than " + std::to_string(kMaxFrames) + " frames (one morph target each)");
    // Morph targets hold differences from the rest mesh.
    frame_.positions.assign(positions.begin(), positions.end());
    compute_normals(frame_);
    Target t{bytes_, {}, {}};
    for (std::size_t i = 0; i < n; ++i) delta_[i] = positions[i] - rest_.positions[i];
    bounds_of(delta_, t.lo, t.hi);
    put(delta_.data(), n * sizeof(Vec3));
    for (std::size_t i = 0; i < n; ++i) delta_[i] = frame_.normals[i] - rest_.normals[i];
    put(delta_.data(), n * sizeof(Vec3));
    targets_.push_back(t);
}

void GlbWriter::finish(const std::filesystem::path& path) {
    using ojson = nlohmann::ordered_json;
    const std::size_t n = rest_.positions.size(), frames = targets_.size();
    const bool uvs = rest_.uvs.size() == 2 * n;
    // The animation: key times, then the weights as a sparse accessor (key f: target f at
    // 1, the rest 0), one index and one value a key rather than frames x frames floats.
    const std::size_t times_offset = bytes_;
    for (std::size_t f = 0; f < frames; ++f) {
        const float t = float(f) / fps_;
        put(&t, sizeof t);
    }
    const std::size_t sparse_index_offset = bytes_;
    for (std::size_t f = 0; f < frames; ++f) {
        const auto k = std::uint32_t(f * frames + f);
        put(&k, sizeof k);
    }
    const std::size_t sparse_value_offset = bytes_;
    for (std::size_t f = 0; f < frames; ++f) {
        const float one = 1.0f;
        put(&one, sizeof one);
    }
    if (std::fflush(file_) != 0 || std::ferror(file_))
        fail(label_, "cannot write: " + errno_text() + " (its scratch file " + scratch_.string() + ")");

    ojson views = ojson::array(), accessors = ojson::array();
    auto view = [&](std::size_t offset, std::size_t length, int target) {
        ojson v = {{"buffer", 0}, {"byteOffset", offset}, {"byteLength", length}};
        if (target) v["target"] = target;
        views.push_back(std::move(v));
        return views.size() - 1;
    };
    auto accessor = [&](ojson a) {
        accessors.push_back(std::move(a));
        return accessors.size() - 1;
    };
    std::array<float, 3> lo, hi;
    bounds_of(rest_.positions, lo, hi);
    std::size_t offset = 0;
    ojson attributes;
    attributes["POSITION"] = accessor({{"bufferView", view(offset, 12 * n, kArrayBuffer)}, {"componentType", kFloat},
                                       {"count", n}, {"type", "VEC3"}, {"min", bounds_json(lo)}, {"max", bounds_json(hi)}});
    offset += 12 * n;
    attributes["NORMAL"] = accessor({{"bufferView", view(offset, 12 * n, kArrayBuffer)}, {"componentType", kFloat},
                                     {"count", n}, {"type", "VEC3"}});
    offset += 12 * n;
    if (uvs) {
        attributes["TEXCOORD_0"] = accessor({{"bufferView", view(offset, 8 * n, kArrayBuffer)}, {"componentType", kFloat},
                                             {"count", n}, {"type", "VEC2"}});
        offset += 8 * n;
    }
    const std::size_t indices = accessor({{"bufferView", view(offset, 4 * rest_.indices.size(), kElementArrayBuffer)},
                                          {"componentType", kUnsignedInt}, {"count", rest_.indices.size()}, {"type", "SCALAR"}});
    ojson targets = ojson::array();
    for (const Target& t : targets_) {
        ojson target;
        target["POSITION"] = accessor({{"bufferView", view(t.offset, 12 * n, kArrayBuffer)}, {"componentType", kFloat},
                                       {"count", n}, {"type", "VEC3"}, {"min", bounds_json(t.lo)}, {"max", bounds_json(t.hi)}});
        target["NORMAL"] = accessor({{"bufferView", view(t.offset + 12 * n, 12 * n, kArrayBuffer)}, {"componentType", kFloat},
                                     {"count", n}, {"type", "VEC3"}});
        targets.push_back(std::move(target));
    }
    const std::string name = rest_.name.empty() ? "mesh" : rest_.name;
    ojson primitive = {{"attributes", std::move(attributes)}, {"indices", indices}, {"mode", 4}};
    if (frames) primitive["targets"] = std::move(targets);
    ojson mesh = {{"name", name}, {"primitives", ojson::array({std::move(primitive)})}};
    if (frames) mesh["weights"] = std::vector<double>(frames, 0.0);
    ojson j = {{"asset", {{"version", "2.0"}, {"generator", "pbdeform"}}},
               {"scene", 0},
               {"scenes", ojson::array({{{"nodes", {0}}}})},
               {"nodes", ojson::array({{{"mesh", 0}, {"name", name}}})}};
    if (frames) {
        const std::size_t input = accessor({{"bufferView", view(times_offset, 4 * frames, 0)}, {"componentType", kFloat},
                                            {"count", frames}, {"type", "SCALAR"},
                                            {"min", {0.0}}, {"max", {double(float(frames - 1) / fps_)}}});
        const std::size_t index_view = view(sparse_index_offset, 4 * frames, 0);
        const std::size_t value_view = view(sparse_value_offset, 4 * frames, 0);
        const std::size_t output = accessor({{"componentType", kFloat}, {"count", frames * frames}, {"type", "SCALAR"},
                                             {"sparse", {{"count", frames},
                                                         {"indices", {{"bufferView", index_view}, {"componentType", kUnsignedInt}}},
                                                         {"values", {{"bufferView", value_view}}}}}});
        j["animations"] = ojson::array({{{"name", "simulation"},
                                         {"samplers", ojson::array({{{"input", input}, {"output", output}, {"interpolation", "LINEAR"}}})},
                                         {"channels", ojson::array({{{"sampler", 0}, {"target", {{"node", 0}, {"path", "weights"}}}}})}}});
    }
    j["meshes"] = ojson::array({std::move(mesh)});
    j["accessors"] = std::move(accessors);
    j["bufferViews"] = std::move(views);
    j["buffers"] = ojson::array({{{"byteLength", bytes_}}});
    std::string text = j.dump(-1, ' ', false, ojson::error_handler_t::replace);
    while (text.size() % 4) text += ' ';
    const std::uint64_t total = 12 + 8 + text.size() + 8 + bytes_;
    if (total > 0xffffffffull) fail(label_, "the animation would be " + std::to_string(total) + " bytes (a .glb holds at most 4 GiB)");

    std::FILE* out = std::fopen(path.c_str(), "wb");
    if (!out) fail(path, "cannot write: " + errno_text());
    bool good = true;
    int error = 0;  // errno of the first failure
    auto check = [&](bool ok) {
        if (!ok && good) error = errno;
        good = good && ok;
    };
    auto write = [&](const void* data, std::size_t size) {
        if (good) check(std::fwrite(data, 1, size, out) == size);
    };
    auto u32 = [&](std::uint64_t v) {
        const auto x = std::uint32_t(v);
        write(&x, 4);
    };
    write("glTF", 4), u32(2), u32(total);
    u32(text.size()), write("JSON", 4), write(text.data(), text.size());
    u32(bytes_), write("BIN\0", 4);
    // The binary chunk from the scratch file, a block at a time.
    std::FILE* in = std::freopen(scratch_.c_str(), "rb", file_);
    file_ = in;
    if (!in) {
        std::fclose(out);
        fail(scratch_, "cannot read back: " + errno_text());
    }
    std::vector<char> block(1 << 20);
    std::size_t copied = 0;
    while (good && copied < bytes_) {
        const std::size_t got = std::fread(block.data(), 1, std::min(block.size(), bytes_ - copied), in);
        if (got == 0) break;
        write(block.data(), got);
        copied += got;
    }
    if (good && copied != bytes_) {
        std::fclose(out);
        fail(scratch_, "cannot read back: " + errno_text());
    }
    check(std::fflush(out) == 0);
    check(std::fclose(out) == 0);
    if (!good) fail(path, std::string("cannot write: ") + std::strerror(error));
    std::fclose(file_);
    file_ = nullptr;
    std::error_code ec;
    std::filesystem::remove(scratch_, ec);
}

void write_glb(const std::filesystem::path& path, const Mesh& rest,
               const std::vector<std::vector<Vec3>>& frame_positions, float fps) {
    if (frame_positions.empty() && !(fps > 0)) fps = 1;  // no animation: fps unused
    const std::filesystem::path scratch = path.string() + ".bin-scratch";
    GlbWriter writer(path, scratch, rest, fps);
    for (const auto& f : frame_positions) writer.add_frame(f);
    writer.finish(path);
}

}  // namespace pbdeform
