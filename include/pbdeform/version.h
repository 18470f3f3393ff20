// The library's version; CMake checks these against the project's at configure time.
#pragma once

#define PBDEFORM_VERSION_MAJOR 0
#define PBDEFORM_VERSION_MINOR 1
#define PBDEFORM_VERSION_PATCH 0
#define PBDEFORM_VERSION "0.1.0"
// One number to compare: MAJOR * 10000 + MINOR * 100 + PATCH.
#define PBDEFORM_VERSION_NUMBER (PBDEFORM_VERSION_MAJOR * 10000 + PBDEFORM_VERSION_MINOR * 100 + PBDEFORM_VERSION_PATCH)
