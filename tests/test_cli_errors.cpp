// Bad input through the command, one scene per error kind of scene-format.md: `run` and
// `validate` exit 2, print one line "FILE: /pointer: ...", and write nothing. The loader's
// own messages are checked in test_scene.cpp; this is the command's side of the contract.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;

namespace {

struct BadInput {
    const char* name;
    std::string scene;    // written to NAME.json; empty: no file at all
    std::string pointer;  // expected after "FILE: "
    std::string words;    // also expected in the line
};

const std::string kLattice = R"("lattice": { "min": [0, 0, 0], "max": [0.1, 0.1, 0.1], "spacing": 0.1 })";

class CliBadInput : public ::testing::TestWithParam<BadInput> {
protected:
    void SetUp() override {
        if (std::string(PBDEFORM_CLI).empty()) GTEST_SKIP() << "built without the command";
        dir_ = fs::temp_directory_path() / ("pbdeform-cli-errors-" + std::to_string(::getpid()) + "-" + GetParam().name);
        fs::remove_all(dir_);
        fs::create_directories(dir_);
        // A file that exists but is no mesh, for the "cannot load" kind.
        std::ofstream(dir_ / "broken.obj") << "v 0 0 0\nf 1 2 3\n";
    }
    void TearDown() override {
        if (!dir_.empty()) fs::remove_all(dir_);
    }
    // Runs the command; returns the exit status and stderr.
    int run(const std::string& args, std::string& err) const {
        const fs::path log = dir_ / "stderr.txt";
        const std::string cmd = "cd '" + dir_.string() + "' && " + PBDEFORM_CLI + " " + args + " 2>'" + log.string() + "'";
        const int rc = std::system(cmd.c_str());
        std::ifstream f(log);
        err.assign(std::istreambuf_iterator<char>(f), {});
        fs::remove(log);
        return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    }
    fs::path dir_;
};

TEST_P(CliBadInput, ExitTwoOneLineNothingWritten) {
    const BadInput& c = GetParam();
    const std::string file = std::string(c.name) + ".json";
    if (!c.scene.empty()) std::ofstream(dir_ / file) << c.scene;
    for (const std::string verb : {"run", "validate"}) {
        std::string err;
        const std::string args = verb == "run" ? "run " + file + " --quiet --out out" : "validate " + file;
        EXPECT_EQ(run(args, err), 2) << verb << ": " << err;
        EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << verb << ": " << err;
        EXPECT_EQ(err.rfind(file + ": " + c.pointer, 0), 0u) << verb << ": " << err;
        EXPECT_NE(err.find(c.words), std::string::npos) << verb << ": wanted '" << c.words << "' in " << err;
        EXPECT_FALSE(fs::exists(dir_ / "out")) << verb << " wrote its output folder";
    }
}

std::string scene(const std::string& bodies, const std::string& rest = "") {
    return R"({ "format": "pbdeform/scene@1", "bodies": [ )" + bodies + " ]" + rest + " }";
}

INSTANTIATE_TEST_SUITE_P(
    Kinds, CliBadInput,
    ::testing::Values(
        BadInput{"no_file", "", "cannot open", "cannot open the file"},
        BadInput{"empty_file", " ", "line 1, column", "invalid JSON"},
        BadInput{"syntax", "{\n  \"duration\": 1,\n  \"bodies\": [ }\n", "line 3, column", "invalid JSON"},
        BadInput{"unknown_key", scene("{ " + kLattice + ", \"stifness\": 1 }"), "/bodies/0/stifness", "unknown key"},
        BadInput{"key_with_newline", R"({ "bad\nkey": 1 })", "/bad\\nkey", "unknown key"},
        BadInput{"wrong_type", R"({ "duration": "long" })", "/duration", "found the string \"long\""},
        BadInput{"out_of_range", R"({ "solver": { "dt": 0 } })", "/solver/dt", "> 0"},
        BadInput{"missing_key", scene(R"({ "lattice": { "min": [0, 0, 0], "max": [1, 1, 1] } })"), "/bodies/0/lattice/spacing",
                 "missing key"},
        BadInput{"shape_sources", scene(R"({ "name": "x" })"), "/bodies/0", "exactly one shape source"},
        BadInput{"index_range", scene(R"({ "particles": { "positions": [[0, 0, 0]] }, "fixed": [4] })"), "/bodies/0/fixed/0",
                 "[0, 1)"},
        BadInput{"duplicate_name", scene("{ \"name\": \"a\", " + kLattice + " }, { \"name\": \"a\", " + kLattice + " }"),
                 "/bodies/1/name", "unique name"},
        BadInput{"format", R"({ "format": "pbdeform/scene@9" })", "/format", "pbdeform/scene@1"},
        BadInput{"missing_mesh_file", R"({ "colliders": [ { "type": "mesh", "mesh": "ramp.obj" } ] })", "/colliders/0/mesh", "cannot load"},
        BadInput{"missing_mesh", scene("{ " + kLattice + R"(, "skin": { "mesh": "nowhere.obj" } })"), "/bodies/0/skin/mesh",
                 "cannot load 'nowhere.obj'"},
        BadInput{"broken_mesh", scene(R"({ "mesh_cage": { "mesh": "broken.obj", "spacing": 0.1 } })"), "/bodies/0/mesh_cage/mesh",
                 "cannot load 'broken.obj'"},
        BadInput{"collider", R"({ "colliders": [ { "type": "sphere", "center": [0, 0, 0], "radius": -1 } ] })", "/colliders/0/radius",
                 "> 0"},
        BadInput{"world_refuses",
                 scene(R"({ "particles": { "positions": [[0, 1, 0], [0, 1, 0]] }, "links": { "pairs": [[0, 1]], "break": 0.1 } })"),
                 "/", "zero rest length"}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

}  // namespace
