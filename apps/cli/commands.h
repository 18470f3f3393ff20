// Commands of the pbdeform executable that live outside main.cpp. Each takes main's
// arguments (argv[1] is the command's name) and returns the exit status:
// 0 done, 1 the work failed, 2 bad input (the convention of run and validate).
#pragma once

namespace pbdeform::cli {

// pbdeform plot DIR [--out FILE]: DIR/stats.csv -> DIR/stats.png. Always available.
int cmd_plot(int argc, char** argv);

// pbdeform render SCENE.json --out DIR [...]: PNG frames rendered offscreen. Exits 2 with
// a message when the executable was built without the renderer (PBDEFORM_BUILD_VIEWER off).
int cmd_render(int argc, char** argv);

extern const char* const kPlotUsage;
extern const char* const kRenderUsage;
// One line each for `pbdeform --help`.
extern const char* const kPlotAbout;
extern const char* const kRenderAbout;

}  // namespace pbdeform::cli
