// Every scene in examples/ validates and runs to a finite end state.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "pbdeform/scene.h"

using namespace pbdeform;
namespace fs = std::filesystem;

namespace {

std::vector<std::string> example_scenes() {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(PBDEFORM_SOURCE_DIR "/examples"))
        if (e.path().extension() == ".json") out.push_back(e.path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
}

}  // namespace

class Example : public ::testing::TestWithParam<std::string> {};

TEST_P(Example, ValidatesAndRunsToAFiniteEnd) {
    auto r = io::load_scene(fs::path(PBDEFORM_SOURCE_DIR "/examples") / GetParam());
    ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors.front());
    const io::Scene& s = *r.scene;
    World w = io::make_world(s);
    const long frames = std::lround(s.duration / double(s.solver.dt));
    for (long f = 0; f < frames; ++f) {
        w.step(s.solver.dt);
        ASSERT_FALSE(w.find_non_finite().has_value()) << "non-finite at frame " << f;
    }
    for (std::size_t b = 0; b < w.body_count(); ++b) {
        const Aabb box = w.aabb(w.body_at(b));
        EXPECT_LT(std::max(length(box.min), length(box.max)), 1000.0f);
    }
}

INSTANTIATE_TEST_SUITE_P(Scenes, Example, ::testing::ValuesIn(example_scenes()), [](const auto& param_info) {
    std::string name = param_info.param.substr(0, param_info.param.size() - 5);
    for (char& c : name)
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
    return name;
});
