// pbdeform plot: a run's stats.csv as a PNG chart, drawn in software (no OpenGL), so it
// is there in every build.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "../render/image.h"
#include "commands.h"
#include "options.h"

namespace fs = std::filesystem;
using pbdeform::image::Image;
using pbdeform::image::Rgba;

namespace pbdeform::cli {

const char* const kPlotUsage = "       pbdeform plot DIR [--out FILE]          (DIR/stats.csv -> DIR/stats.png)\n";
const char* const kPlotAbout = "chart a run's stats.csv: kinetic energy, largest link strain, broken links (DIR/stats.png)";

namespace {

struct Table {
    std::vector<std::string> names;
    std::vector<std::vector<double>> columns;
    const std::vector<double>* column(const std::string& name) const {
        for (std::size_t i = 0; i < names.size(); ++i)
            if (names[i] == name) return &columns[i];
        return nullptr;
    }
};

std::vector<std::string> split_csv(const std::string& line) {
    std::vector<std::string> out;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) {
        while (!cell.empty() && (cell.back() == '\r' || cell.back() == ' ')) cell.pop_back();
        out.push_back(cell);
    }
    return out;
}

// Every row must have a number in every column: a short or garbled row is an error with
// its line number, not a silent gap in the chart.
bool read_table(const fs::path& file, Table& t, std::string& error) {
    std::error_code ec;
    if (fs::exists(file, ec) && !fs::is_regular_file(file, ec)) {  // a FIFO would block the open
        error = file.string() + ": expected a file, found a directory, FIFO or device";
        return false;
    }
    std::ifstream in(file);
    if (!in) {
        error = file.string() + ": cannot read (run `pbdeform run SCENE --out DIR` first)";
        return false;
    }
    std::string line;
    if (!std::getline(in, line)) {
        error = file.string() + ": empty, expected a header line";
        return false;
    }
    t.names = split_csv(line);
    t.columns.assign(t.names.size(), {});
    int line_no = 1;
    while (std::getline(in, line)) {
        ++line_no;
        if (line.empty() || line == "\r") continue;
        auto cells = split_csv(line);
        if (cells.size() != t.names.size()) {
            error = file.string() + ":" + std::to_string(line_no) + ": expected " + std::to_string(t.names.size()) +
                    " values, found " + std::to_string(cells.size());
            return false;
        }
        for (std::size_t i = 0; i < cells.size(); ++i) {
            char* end = nullptr;
            double v = std::strtod(cells[i].c_str(), &end);
            if (cells[i].empty() || end != cells[i].c_str() + cells[i].size()) {
                error = file.string() + ":" + std::to_string(line_no) + ": column " + t.names[i] +
                        ": expected a number, found '" + cells[i] + "'";
                return false;
            }
            t.columns[i].push_back(v);
        }
    }
    return true;
}

// Tick step of 1, 2 or 5 times a power of ten giving about `target` ticks over the range.
double nice_step(double range, int target) {
    if (!(range > 0)) return 1;
    double raw = range / target;
    double p = std::pow(10.0, std::floor(std::log10(raw)));
    double m = raw / p;
    return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}

std::string tick_label(double v, double step) {
    char buf[32];
    if (v == 0) return "0";
    double a = std::fabs(v);
    if (a >= 1e5 || a < 1e-3)
        std::snprintf(buf, sizeof buf, "%.1e", v);
    else {
        int decimals = std::max(0, int(-std::floor(std::log10(step) + 1e-9)));
        std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
    }
    return buf;
}

struct Panel {
    std::string title;
    const std::vector<double>* y;
    Rgba colour;
};

void draw_panel(Image& img, int x0, int y0, int x1, int y1, const std::vector<double>& t, const Panel& p,
                bool x_labels) {
    const Rgba axis{40, 40, 40, 255}, grid{225, 225, 225, 255}, text{30, 30, 30, 255};
    image::draw_text(img, x0, y0 - image::text_height() - 6, p.title, text);
    if (!p.y || p.y->empty() || t.empty()) {
        image::draw_text(img, x0 + 10, (y0 + y1) / 2, "no data", text);
        return;
    }
    const auto& y = *p.y;
    double tmin = t.front(), tmax = t.back();
    if (!std::isfinite(tmin) || !std::isfinite(tmax)) {
        image::draw_text(img, x0 + 10, (y0 + y1) / 2, "no finite times", text);
        return;
    }
    if (!(tmax > tmin)) tmax = tmin + std::max(1.0, std::fabs(tmin) * 1e-3);  // +1 is nothing at 1e17
    double ymin = 0, ymax = 0;
    for (double v : y)
        if (std::isfinite(v)) ymin = std::min(ymin, v), ymax = std::max(ymax, v);
    if (!(ymax > ymin)) ymax = ymin + std::max(1.0, std::fabs(ymin) * 1e-3);
    const double ystep = nice_step(ymax - ymin, 5);
    ymin = std::floor(ymin / ystep) * ystep;
    ymax = std::ceil(ymax / ystep) * ystep;
    const double xstep = nice_step(tmax - tmin, 8);

    auto px = [&](double v) { return float(x0) + float((v - tmin) / (tmax - tmin)) * float(x1 - x0); };
    auto py = [&](double v) { return float(y1) - float((v - ymin) / (ymax - ymin)) * float(y1 - y0); };

    // Ticks by count, not by adding the step until past the end: at t = 1e17 a step of 0.1
    // added nothing and the loop never ended.
    const auto ticks = [](double first, double last, double step) {
        const double n = std::floor((last - first) / step + 1e-9) + 1;
        return n >= 1 && n <= 200 ? int(n) : n > 200 ? 200 : 0;
    };
    const int yticks = ticks(ymin, ymax + 0.5 * ystep - 1e-9 * ystep, ystep);
    for (int k = 0; k < yticks; ++k) {
        const double v = ymin + k * ystep;
        float yy = py(v);
        image::draw_line(img, float(x0), yy, float(x1), yy, grid);
        image::draw_line(img, float(x0) - 6, yy, float(x0), yy, axis);
        std::string l = tick_label(v, ystep);
        image::draw_text(img, x0 - 10 - image::text_width(l), int(yy) - image::text_height() / 2, l, text);
    }
    const double xfirst = std::ceil(tmin / xstep) * xstep;
    const int xticks = ticks(xfirst, tmax + 1e-9, xstep);
    for (int k = 0; k < xticks; ++k) {
        const double v = xfirst + k * xstep;
        float xx = px(v);
        image::draw_line(img, xx, float(y0), xx, float(y1), grid);
        image::draw_line(img, xx, float(y1), xx, float(y1) + 6, axis);
        if (x_labels) {
            std::string l = tick_label(v, xstep);
            image::draw_text(img, int(xx) - image::text_width(l) / 2, y1 + 10, l, text);
        }
    }
    image::draw_line(img, float(x0), float(y0), float(x0), float(y1), axis, 1.5f);
    image::draw_line(img, float(x0), float(y1), float(x1), float(y1), axis, 1.5f);
    const std::size_t n = std::min(t.size(), y.size());
    for (std::size_t i = 1; i < n; ++i) {
        if (!std::isfinite(y[i - 1]) || !std::isfinite(y[i])) continue;
        image::draw_line(img, px(t[i - 1]), py(y[i - 1]), px(t[i]), py(y[i]), p.colour, 2.0f);
    }
}

}  // namespace

int cmd_plot(int argc, char** argv) {
    std::string dir, out;
    CLI::App app{kPlotAbout, "pbdeform plot"};
    app.add_option("dir", dir, "a run's output folder (its stats.csv)")->type_name("DIR");
    app.add_option("--out", out, "the chart's file (default DIR/stats.png)")->type_name("FILE");
    app.footer("Exit status: 0 done, 1 the image cannot be written, 2 stats.csv missing or garbled (naming the line).");
    const auto bad = [](const std::string& what) {
        std::cerr << "pbdeform: plot: " << what << "\nusage:\n" << kPlotUsage;
        return 2;
    };
    Extras extras;
    if (auto rc = parse_command(app, argc, argv, {{"--out", "--out needs a file name"}}, bad, extras)) return *rc;
    if (!extras.unknown_options.empty()) return bad("unknown option " + extras.unknown_options.front());
    if (!extras.positionals.empty()) {
        std::cerr << "pbdeform: plot takes one directory\nusage:\n" << kPlotUsage;
        return 2;
    }
    if (dir.empty()) {
        std::cerr << "pbdeform: plot needs a run directory\nusage:\n" << kPlotUsage;
        return 2;
    }
    Table table;
    std::string error;
    if (!read_table(fs::path(dir) / "stats.csv", table, error)) {
        std::cerr << error << '\n';
        return 2;
    }
    const std::vector<double>* t = table.column("t");
    if (!t) {
        std::cerr << dir << "/stats.csv: no column 't'\n";
        return 2;
    }
    const Panel panels[] = {
        {"kinetic energy (J)", table.column("kinetic_energy"), {200, 90, 20, 255}},
        {"max link strain", table.column("max_link_strain"), {30, 100, 200, 255}},
        {"broken links", table.column("broken_links"), {180, 30, 40, 255}},
    };
    const int width = 1200, panel_h = 220, top = 70, gap = 70, left = 120, right = 40;
    const int height = top + 3 * panel_h + 2 * gap + 80;
    Image img(width, height);
    const std::string title = "pbdeform run: " + fs::path(dir).filename().string() + "  (" +
                              std::to_string(t->size()) + " frames)";
    image::draw_text(img, left, 16, title, {0, 0, 0, 255}, 3);
    for (int i = 0; i < 3; ++i) {
        int y0 = top + i * (panel_h + gap);
        draw_panel(img, left, y0, width - right, y0 + panel_h, *t, panels[i], true);
    }
    const std::string xl = "time (s)";
    image::draw_text(img, (left + width - right - image::text_width(xl)) / 2, height - 36, xl, {30, 30, 30, 255});
    fs::path target = out.empty() ? fs::path(dir) / "stats.png" : fs::path(out);
    if (!image::write_png(target, img)) {
        std::cerr << "pbdeform: plot: cannot write " << target.string() << '\n';
        return 1;
    }
    std::cerr << "pbdeform: wrote " << target.string() << '\n';
    return 0;
}

}  // namespace pbdeform::cli
