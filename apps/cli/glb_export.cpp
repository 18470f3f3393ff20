#include "glb_export.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <string>

#include <nlohmann/json.hpp>

namespace pbdeform::cli {

namespace {

constexpr int kShort = 5122, kUnsignedShort = 5123, kUnsignedInt = 5125, kFloat = 5126;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
constexpr float kUnit = 32767.0f;  // a normalised SHORT's 1.0

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what) { throw MeshError(path.string() + ": " + what); }
std::string errno_text() { return std::strerror(errno); }

nlohmann::ordered_json triple(const std::array<float, 3>& v) { return {double(v[0]), double(v[1]), double(v[2])}; }

}  // namespace

QuantisedGlbWriter::QuantisedGlbWriter(const std::filesystem::path& label, const std::filesystem::path& scratch, const Mesh& rest,
                                       float fps)
    : label_(label), scratch_(scratch), rest_(rest), fps_(fps) {
    const std::size_t n = rest_.positions.size();
    if (n == 0 || rest_.indices.empty()) fail(label_, "nothing to write: the mesh has no triangles");
    if (rest_.indices.size() % 3 != 0) fail(label_, "index count is not a multiple of 3");
    for (std::uint32_t i : rest_.indices)
        if (i >= n) fail(label_, "vertex index " + std::to_string(i) + " out of range");
    if (!(fps_ > 0 && std::isfinite(fps_))) fail(label_, "fps must be positive");
    if (rest_.normals.size() != n) compute_normals(rest_);
    wide_indices_ = n > 65535;
    file_ = std::fopen(scratch_.c_str(), "wb");
    if (!file_) fail(label_, "cannot write: " + errno_text() + " (its scratch file " + scratch_.string() + ")");
    put(rest_.positions.data(), n * sizeof(Vec3));
    put(rest_.normals.data(), n * sizeof(Vec3));
    if (rest_.uvs.size() == 2 * n) {
        std::vector<float> uv(rest_.uvs);
        for (std::size_t i = 1; i < uv.size(); i += 2) uv[i] = 1.0f - uv[i];  // glTF v points down
        put(uv.data(), uv.size() * sizeof(float));
    }
    put(rest_.indices.data(), rest_.indices.size() * sizeof(std::uint32_t));
    frame_ = rest_;
}

QuantisedGlbWriter::~QuantisedGlbWriter() {
    if (file_) std::fclose(file_);
    std::error_code ec;
    if (!scratch_.empty()) std::filesystem::remove(scratch_, ec);
}

void QuantisedGlbWriter::put(const void* data, std::size_t bytes) {
    static_assert(sizeof(Vec3) == 12);
    if (bytes && std::fwrite(data, 1, bytes, file_) != bytes)
        fail(label_, "cannot write: " + errno_text() + " (its scratch file " + scratch_.string() + ")");
    bytes_ += bytes;
}

// Every buffer view starts on a 4-byte boundary.
void QuantisedGlbWriter::pad() {
    static const char zeros[4] = {};
    if (bytes_ % 4) put(zeros, 4 - bytes_ % 4);
}

void QuantisedGlbWriter::add_frame(std::span<const Vec3> positions) {
    const std::size_t n = rest_.positions.size();
    if (positions.size() != n)
        fail(label_, "frame " + std::to_string(targets_.size()) + " has " + std::to_string(positions.size()) + " positions, the mesh " +
                         std::to_string(n));
    if (targets_.size() >= kMaxFrames) fail(label_, "more than " + std::to_string(kMaxFrames) + " frames (one morph target each)");
    frame_.positions.assign(positions.begin(), positions.end());
    compute_normals(frame_);
    // One scale for the frame's position and normal differences: the weight that plays it.
    float scale = 0;
    for (std::size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) {
            scale = std::max(scale, std::fabs(positions[i][c] - rest_.positions[i][c]));
            scale = std::max(scale, std::fabs(frame_.normals[i][c] - rest_.normals[i][c]));
        }
    if (!(scale > 0) || !std::isfinite(scale)) scale = 1;  // nothing moved (or nothing finite): zeros
    auto quantise = [&](float d) { return std::int16_t(std::lround(std::clamp(d / scale, -1.0f, 1.0f) * kUnit)); };
    moved_.clear();
    qpos_.clear();
    qnrm_.clear();
    Target t{};
    t.weight = scale;
    t.lo = {0, 0, 0}, t.hi = {0, 0, 0};
    for (std::size_t i = 0; i < n; ++i) {
        std::int16_t p[3], q[3];
        bool any = false;
        for (int c = 0; c < 3; ++c) {
            p[c] = quantise(positions[i][c] - rest_.positions[i][c]);
            q[c] = quantise(frame_.normals[i][c] - rest_.normals[i][c]);
            any = any || p[c] != 0 || q[c] != 0;
        }
        if (!any && !(i + 1 == n && moved_.empty())) continue;  // a sparse accessor holds at least one entry
        moved_.push_back(std::uint32_t(i));
        for (int c = 0; c < 3; ++c) {
            qpos_.push_back(p[c]), qnrm_.push_back(q[c]);
            t.lo[std::size_t(c)] = std::min(t.lo[std::size_t(c)], float(p[c]) / kUnit);
            t.hi[std::size_t(c)] = std::max(t.hi[std::size_t(c)], float(p[c]) / kUnit);
        }
    }
    t.count = moved_.size();
    pad();
    t.indices = bytes_;
    if (wide_indices_) {
        put(moved_.data(), moved_.size() * 4);
    } else {
        std::vector<std::uint16_t> narrow(moved_.begin(), moved_.end());
        put(narrow.data(), narrow.size() * 2);
    }
    pad();
    t.positions = bytes_;
    put(qpos_.data(), qpos_.size() * 2);
    pad();
    t.normals = bytes_;
    put(qnrm_.data(), qnrm_.size() * 2);
    targets_.push_back(t);
}

void QuantisedGlbWriter::finish(const std::filesystem::path& path) {
    using ojson = nlohmann::ordered_json;
    const std::size_t n = rest_.positions.size(), frames = targets_.size();
    const bool uvs = rest_.uvs.size() == 2 * n;
    // The animation: key times, then the weights as a sparse accessor (key f: target f at its
    // scale, the rest 0), one index and one value a key rather than frames x frames floats.
    pad();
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
    for (const Target& t : targets_) put(&t.weight, sizeof t.weight);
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
    std::array<float, 3> lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
    for (Vec3 p : rest_.positions)
        for (int c = 0; c < 3; ++c) lo[std::size_t(c)] = std::min(lo[std::size_t(c)], p[c]), hi[std::size_t(c)] = std::max(hi[std::size_t(c)], p[c]);
    std::size_t offset = 0;
    ojson attributes;
    attributes["POSITION"] = accessor({{"bufferView", view(offset, 12 * n, kArrayBuffer)}, {"componentType", kFloat},
                                       {"count", n}, {"type", "VEC3"}, {"min", triple(lo)}, {"max", triple(hi)}});
    offset += 12 * n;
    attributes["NORMAL"] = accessor({{"bufferView", view(offset, 12 * n, kArrayBuffer)}, {"componentType", kFloat}, {"count", n}, {"type", "VEC3"}});
    offset += 12 * n;
    if (uvs) {
        attributes["TEXCOORD_0"] = accessor({{"bufferView", view(offset, 8 * n, kArrayBuffer)}, {"componentType", kFloat}, {"count", n}, {"type", "VEC2"}});
        offset += 8 * n;
    }
    const std::size_t indices = accessor({{"bufferView", view(offset, 4 * rest_.indices.size(), kElementArrayBuffer)},
                                          {"componentType", kUnsignedInt}, {"count", rest_.indices.size()}, {"type", "SCALAR"}});
    ojson targets = ojson::array();
    for (const Target& t : targets_) {
        const std::size_t index_view = view(t.indices, t.count * (wide_indices_ ? 4 : 2), 0);
        auto sparse = [&](std::size_t values) {
            return ojson{{"count", t.count},
                         {"indices", {{"bufferView", index_view}, {"componentType", wide_indices_ ? kUnsignedInt : kUnsignedShort}}},
                         {"values", {{"bufferView", view(values, t.count * 6, 0)}}}};
        };
        ojson target;
        target["POSITION"] = accessor({{"componentType", kShort}, {"normalized", true}, {"count", n}, {"type", "VEC3"},
                                       {"min", triple(t.lo)}, {"max", triple(t.hi)}, {"sparse", sparse(t.positions)}});
        target["NORMAL"] = accessor({{"componentType", kShort}, {"normalized", true}, {"count", n}, {"type", "VEC3"}, {"sparse", sparse(t.normals)}});
        targets.push_back(std::move(target));
    }
    const std::string name = rest_.name.empty() ? "mesh" : rest_.name;
    ojson primitive = {{"attributes", std::move(attributes)}, {"indices", indices}, {"mode", 4}};
    if (frames) primitive["targets"] = std::move(targets);
    ojson mesh = {{"name", name}, {"primitives", ojson::array({std::move(primitive)})}};
    if (frames) mesh["weights"] = std::vector<double>(frames, 0.0);
    ojson j = {{"asset", {{"version", "2.0"}, {"generator", "pbdeform"}}},
               {"extensionsUsed", {"KHR_mesh_quantization"}},
               {"extensionsRequired", {"KHR_mesh_quantization"}},
               {"scene", 0},
               {"scenes", ojson::array({{{"nodes", {0}}}})},
               {"nodes", ojson::array({{{"mesh", 0}, {"name", name}}})}};
    if (frames) {
        const std::size_t input = accessor({{"bufferView", view(times_offset, 4 * frames, 0)}, {"componentType", kFloat}, {"count", frames},
                                            {"type", "SCALAR"}, {"min", {0.0}}, {"max", {double(float(frames - 1) / fps_)}}});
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

}  // namespace pbdeform::cli
