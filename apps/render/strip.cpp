#include "strip.h"

#include <algorithm>
#include <cmath>

#include "image.h"

namespace pbdeform::render {

std::vector<StripPick> pick_strip_frames(const RunSurvey& survey, float dt) {
    const long last = survey.frames;
    const auto seconds = [&](double s) { return long(std::lround(s / double(dt))); };
    const long impact = std::clamp(survey.peak_frame(), 0L, last);
    long before = survey.first_contact >= 0 ? survey.first_contact - seconds(0.1) : impact - seconds(0.25);
    before = std::clamp(std::min(before, impact - 1), 0L, last);
    const long after = std::min(last, impact + seconds(0.3));
    std::vector<StripPick> picks;
    for (const StripPick& p : {StripPick{before, "before"}, StripPick{impact, "impact"}, StripPick{after, "after"}, StripPick{last, "end"}})
        if (picks.empty() || p.frame > picks.back().frame) picks.push_back(p);
    return picks;
}

bool write_strip(const std::filesystem::path& file, const std::vector<StripPanel>& panels) {
    std::vector<image::Image> images;
    for (const StripPanel& p : panels) {
        const image::Image full = image::read_png(p.png);
        if (full.width == 0) return false;
        image::Image im = image::downsample(full, full.width >= 960 ? 2 : 1);
        image::fill_rect(im, 0, 0, image::text_width(p.label) + 20, image::text_height() + 16, {255, 255, 255, 200});
        image::draw_text(im, 10, 8, p.label, {20, 20, 20, 255});
        images.push_back(std::move(im));
    }
    if (images.empty()) return false;
    return image::write_png(file, image::hconcat(images, 6, {40, 40, 40, 255}));
}

}  // namespace pbdeform::render
