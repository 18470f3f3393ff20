#!/usr/bin/env python3
"""Writes wall.obj: the render mesh of breakable_wall.json, a 1.2 x 0.8 x 0.1 m slab.

Each face is its own grid (its own uv chart, so positions repeat along the edges) of about
2.5 cm squares, two triangles each, wound counter-clockwise seen from outside; the mesh fills
the wall's lattice box exactly. Standard library only; the output is deterministic.

usage: make_wall.py [OUT.obj]   (default: wall.obj beside this script)
"""
import os
import sys

LO = (-0.6, 0.025, -0.05)
HI = (0.6, 0.825, 0.05)
CELL = 0.025  # grid square, m


def steps(a, b):
    return max(1, round((b - a) / CELL))


def face(out, axis, side):
    """The face normal to `axis` at LO (side -1) or HI (side +1)."""
    u_axis, v_axis = [(1, 2), (2, 0), (0, 1)][axis]
    if side < 0:
        u_axis, v_axis = v_axis, u_axis  # keeps the winding outward
    nu, nv = steps(LO[u_axis], HI[u_axis]), steps(LO[v_axis], HI[v_axis])
    normal = [0.0, 0.0, 0.0]
    normal[axis] = float(side)
    first = len(out["v"])
    for j in range(nv + 1):
        for i in range(nu + 1):
            p = [0.0, 0.0, 0.0]
            p[axis] = HI[axis] if side > 0 else LO[axis]
            p[u_axis] = LO[u_axis] + (HI[u_axis] - LO[u_axis]) * i / nu
            p[v_axis] = LO[v_axis] + (HI[v_axis] - LO[v_axis]) * j / nv
            out["v"].append(p)
            out["vn"].append(normal)
            out["vt"].append((i / nu, j / nv))
    for j in range(nv):
        for i in range(nu):
            a = first + j * (nu + 1) + i
            b, c, d = a + 1, a + nu + 2, a + nu + 1
            out["f"].append((a, b, c))
            out["f"].append((a, c, d))


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "wall.obj")
    out = {"v": [], "vn": [], "vt": [], "f": []}
    for axis in range(3):
        for side in (-1, 1):
            face(out, axis, side)
    with open(path, "w", newline="\n") as f:
        f.write("# breakable_wall.json's render mesh, written by make_wall.py\no wall\n")
        for p in out["v"]:
            f.write("v %.6g %.6g %.6g\n" % tuple(p))
        for t in out["vt"]:
            f.write("vt %.6g %.6g\n" % t)
        for n in out["vn"]:
            f.write("vn %.6g %.6g %.6g\n" % tuple(n))
        for a, b, c in out["f"]:
            f.write("f %d/%d/%d %d/%d/%d %d/%d/%d\n" % (a + 1, a + 1, a + 1, b + 1, b + 1, b + 1, c + 1, c + 1, c + 1))


if __name__ == "__main__":
    main()
