// What every mesh load_mesh returns must satisfy; a fuzzer aborts when one does not.
#pragma once

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "pbdeform/mesh.h"

namespace pbdeform::fuzz {

// Names the broken promise before aborting, so a crash report says which one.
inline void check(bool ok, const char* what) {
    if (ok) return;
    std::fprintf(stderr, "mesh invariant broken: %s\n", what);
    std::abort();
}

inline void check_mesh(const Mesh& m) {
    check(!m.indices.empty() && m.indices.size() % 3 == 0, "whole triangles");
    for (std::uint32_t i : m.indices) check(i < m.positions.size(), "index in range");
    for (Vec3 p : m.positions) check(is_finite(p), "finite position");
    check(m.normals.size() == m.positions.size(), "one normal per vertex");
    for (Vec3 n : m.normals) check(is_finite(n) && std::fabs(length(n) - 1) < 1e-3f, "unit normal");
    check(m.uvs.empty() || m.uvs.size() == 2 * m.positions.size(), "two uvs per vertex or none");
    for (float u : m.uvs) check(std::isfinite(u), "finite uv");
}

}  // namespace pbdeform::fuzz
