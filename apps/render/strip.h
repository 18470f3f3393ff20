// The strip of a rendered run: four moments side by side, each labelled with its time.
// "before" is just before the first contact (or a quarter second before the impact when
// nothing touches), "impact" the frame of largest deformation, "after" 0.3 s later, "end"
// the last frame.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "survey.h"

namespace pbdeform::render {

struct StripPick {
    long frame;
    std::string label;
};

// In increasing frame order; a short run may give fewer than four.
std::vector<StripPick> pick_strip_frames(const RunSurvey& survey, float dt);

struct StripPanel {
    std::filesystem::path png;  // the rendered frame
    std::string label;          // "impact  t = 0.52 s"
};

// Reads the panels, halves those at least 960 wide, labels them and writes them side by
// side; false when a panel cannot be read or the strip cannot be written.
bool write_strip(const std::filesystem::path& file, const std::vector<StripPanel>& panels);

}  // namespace pbdeform::render
