// The command's manners: --help for the command and every subcommand, progress as plain
// lines when stderr is not a terminal, a rerun into the same --out leaves only its own
// frames, and a --gltf animation that is small (quantised sparse morph targets) and
// replays the frames the OBJ files hold.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

const fs::path kExamples = fs::path(PBDEFORM_SOURCE_DIR) / "examples";

struct Result {
    int code = -1;
    std::string out;  // stdout, then stderr when asked
};

// Runs the command with its output captured through a pipe (so not a terminal).
Result run(const std::string& args, bool with_stderr = false) {
    Result r;
    const std::string cmd = std::string(PBDEFORM_CLI) + " " + args + (with_stderr ? " 2>&1" : " 2>/dev/null");
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) return r;
    char buf[4096];
    for (std::size_t n; (n = fread(buf, 1, sizeof buf, p)) > 0;) r.out.append(buf, n);
    const int status = pclose(p);
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return r;
}

class CliManners : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("pbdeform_cli_manners_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
        fs::remove_all(dir_);
        fs::create_directories(dir_ / "meshes");
        fs::copy_file(kExamples / "meshes/rounded_box.obj", dir_ / "meshes/rounded_box.obj");
        fs::copy_file(kExamples / "skinned_cube.json", dir_ / "skinned.json");
    }
    void TearDown() override { fs::remove_all(dir_); }
    std::string at(const std::string& p) const { return (dir_ / p).string(); }
    fs::path dir_;
};

std::string read(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
}

TEST_F(CliManners, HelpListsTheCommandsAndTheirOptions) {
    for (const char* form : {"--help", "-h", "help"}) {
        const Result r = run(form);
        EXPECT_EQ(r.code, 0) << form;
        for (const char* command : {"run", "validate", "render", "plot", "--version"})
            EXPECT_NE(r.out.find(command), std::string::npos) << form << " does not list " << command << ":\n" << r.out;
    }
    struct Page {
        const char* command;
        std::vector<const char*> options;
    };
    for (const Page& p : {Page{"run", {"--out", "--duration", "--threads", "--obj-every", "--gltf", "--snapshot-at", "--restore",
                                       "--allow-outside", "--quiet"}},
                          Page{"validate", {"--allow-outside"}},
                          Page{"plot", {"--out"}}}) {
        const Result r = run(std::string(p.command) + " --help");
        EXPECT_EQ(r.code, 0) << p.command;
        EXPECT_NE(r.out.find(std::string("pbdeform ") + p.command), std::string::npos) << r.out;
        for (const char* o : p.options) EXPECT_NE(r.out.find(o), std::string::npos) << p.command << " --help lacks " << o << ":\n" << r.out;
    }
    // --help wins over what else is given, and writes nothing.
    EXPECT_EQ(run("run nothing.json --out " + at("never") + " --help").code, 0);
    EXPECT_FALSE(fs::exists(at("never")));
    // Bad usage is still exit 2.
    EXPECT_EQ(run("frobnicate").code, 2);
    EXPECT_EQ(run("").code, 2);
    EXPECT_EQ(run("run --out " + at("x")).code, 2);
}

TEST_F(CliManners, ProgressInALogIsPlainLines) {
    const Result r = run("run " + (kExamples / "impact.json").string() + " --duration 0.5 --out " + at("o"), true);
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_EQ(r.out.find('\r'), std::string::npos) << "a carriage return in a log";
    EXPECT_NE(r.out.find("pbdeform: 100%"), std::string::npos) << r.out;
    // One line per tenth at most, so a long run does not flood the log.
    std::istringstream lines(r.out);
    int progress = 0;
    for (std::string line; std::getline(lines, line);) progress += line.find("% ") != std::string::npos;
    EXPECT_GE(progress, 2);
    EXPECT_LE(progress, 11);
}

TEST_F(CliManners, ProgressOnATerminalIsABarRedrawnInPlace) {
    if (std::system("command -v script >/dev/null 2>&1") != 0) GTEST_SKIP() << "script (util-linux) is not installed";
    // script gives the command a pseudo-terminal; its output comes back through the pipe.
    FILE* p = popen(("script -qec '" + std::string(PBDEFORM_CLI) + " run " + (kExamples / "impact.json").string() +
                     " --duration 0.5 --out " + at("o") + "' /dev/null")
                        .c_str(),
                    "r");
    ASSERT_TRUE(p);
    std::string out;
    char buf[4096];
    for (std::size_t n; (n = fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
    ASSERT_EQ(pclose(p), 0) << out;
    EXPECT_NE(out.find("\rpbdeform: ["), std::string::npos) << out;
}

TEST_F(CliManners, ARerunRemovesThePreviousFrames) {
    fs::create_directories(at("o/frames"));
    std::ofstream(at("o/frames/00099.obj")) << "o old\n";
    std::ofstream(at("o/frames/notes.txt")) << "mine\n";
    ASSERT_EQ(run("run " + at("skinned.json") + " --duration 0.1 --obj-every 1 --quiet --out " + at("o")).code, 0);
    auto frames = [&] {
        std::vector<std::string> names;
        for (const auto& e : fs::directory_iterator(at("o/frames")))
            if (e.path().extension() == ".obj") names.push_back(e.path().filename().string());
        std::sort(names.begin(), names.end());
        return names;
    };
    EXPECT_EQ(frames().size(), 7u);  // 0 .. 6
    EXPECT_FALSE(fs::exists(at("o/frames/00099.obj")));
    ASSERT_EQ(run("run " + at("skinned.json") + " --duration 0.1 --obj-every 3 --quiet --out " + at("o")).code, 0);
    EXPECT_EQ(frames(), (std::vector<std::string>{"00000.obj", "00003.obj", "00006.obj"}));
    // A rerun without frames leaves none of the old ones; files that are not frames stay.
    ASSERT_EQ(run("run " + at("skinned.json") + " --duration 0.1 --quiet --out " + at("o")).code, 0);
    EXPECT_TRUE(frames().empty());
    EXPECT_TRUE(fs::exists(at("o/frames/notes.txt")));
}

// Positions of the first object's "v" lines.
std::vector<std::array<float, 3>> obj_vertices(const fs::path& file) {
    std::vector<std::array<float, 3>> v;
    std::istringstream in(read(file));
    for (std::string line; std::getline(in, line);)
        if (line.rfind("v ", 0) == 0) {
            std::array<float, 3> p{};
            std::istringstream(line.substr(2)) >> p[0] >> p[1] >> p[2];
            v.push_back(p);
        }
    return v;
}

TEST_F(CliManners, GltfIsQuantisedSparseAndReplaysTheFrames) {
    // 0.5 s and 1 s at 60 Hz, every 10th frame: 4 and 7 frames in the file.
    ASSERT_EQ(run("run " + at("skinned.json") + " --duration 0.5 --obj-every 10 --quiet --out " + at("a") + " --gltf " + at("a.glb")).code, 0);
    ASSERT_EQ(run("run " + at("skinned.json") + " --duration 1 --obj-every 10 --quiet --out " + at("b") + " --gltf " + at("b.glb")).code, 0);
    const std::string file = read(at("b.glb"));
    ASSERT_EQ(file.substr(0, 4), "glTF");
    std::uint32_t json_len = 0;
    std::memcpy(&json_len, file.data() + 12, 4);
    const json j = json::parse(file.substr(20, json_len));
    const std::size_t bin = 28 + json_len;
    const auto& acc = j["accessors"];
    const auto& views = j["bufferViews"];
    const std::size_t n = acc[0]["count"];
    ASSERT_EQ(n, 3750u);
    EXPECT_EQ(j["extensionsUsed"][0], "KHR_mesh_quantization");
    // The size a frame adds: at most 15 bytes a vertex (float targets take 24) and a little JSON.
    const double per_frame = double(fs::file_size(at("b.glb")) - fs::file_size(at("a.glb"))) / 3.0;
    EXPECT_LT(per_frame, 15.0 * double(n) + 1024) << per_frame << " bytes per frame";
    std::cout << "[ glb      ] " << per_frame << " bytes per frame for " << n << " vertices\n";

    // Frame 60 (the 7th target) decoded: rest + weight * q / 32767, as a viewer plays it.
    const auto& targets = j["meshes"][0]["primitives"][0]["targets"];
    ASSERT_EQ(targets.size(), 7u);
    const auto& weights = acc[j["animations"][0]["samplers"][0]["output"].get<std::size_t>()];
    const auto& wv = views[weights["sparse"]["values"]["bufferView"].get<std::size_t>()];
    float weight = 0;
    std::memcpy(&weight, file.data() + bin + wv["byteOffset"].get<std::size_t>() + 6 * 4, 4);
    const auto& pos = acc[targets[6]["POSITION"].get<std::size_t>()];
    ASSERT_EQ(pos["componentType"], 5122);
    ASSERT_TRUE(pos["normalized"].get<bool>());
    const std::size_t count = pos["sparse"]["count"];
    const auto& iv = views[pos["sparse"]["indices"]["bufferView"].get<std::size_t>()];
    const auto& vv = views[pos["sparse"]["values"]["bufferView"].get<std::size_t>()];
    std::vector<std::array<float, 3>> rest(n), now;
    const auto& rv = views[acc[0]["bufferView"].get<std::size_t>()];
    std::memcpy(rest.data(), file.data() + bin + rv["byteOffset"].get<std::size_t>(), 12 * n);
    now = rest;
    for (std::size_t k = 0; k < count; ++k) {
        std::uint16_t index = 0;
        std::memcpy(&index, file.data() + bin + iv["byteOffset"].get<std::size_t>() + 2 * k, 2);
        ASSERT_EQ(pos["sparse"]["indices"]["componentType"], 5123);
        for (int c = 0; c < 3; ++c) {
            std::int16_t q = 0;
            std::memcpy(&q, file.data() + bin + vv["byteOffset"].get<std::size_t>() + 6 * k + 2 * std::size_t(c), 2);
            now[index][std::size_t(c)] += weight * float(q) / 32767.0f;
        }
    }
    const auto obj = obj_vertices(at("b/frames/00060.obj"));
    ASSERT_EQ(obj.size(), n);
    float worst = 0;
    for (std::size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) worst = std::max(worst, std::fabs(now[i][std::size_t(c)] - obj[i][std::size_t(c)]));
    EXPECT_LT(worst, 1e-4f) << "the decoded frame is off the OBJ frame by " << worst << " m";
}

}  // namespace
