#!/usr/bin/env python3
"""Writes ribbed_crate.obj: a 50 cm rounded crate, the flagship's render mesh.

Each face is a grid mapped onto a box with 3 cm rounded edges; the side faces carry two
pressed grooves across them (three planks) and every face a pressed border frame, so the
shading shows where the surface is flat and where a dent bends it. The grid is finer across
each groove, so the creases stay sharp. Standard library only; the output is deterministic.

usage: make_ribbed_crate.py [OUT.obj]   (default: ribbed_crate.obj beside this script)
"""
import math
import os
import sys

HALF = 0.25          # half extent, m
RADIUS = 0.03        # edge rounding, m
DEPTH = 0.004        # groove depth, m
WIDTH = 0.045        # groove half width in face coordinates (-1..1)
PLANKS = (-1.0 / 3.0, 1.0 / 3.0)   # groove lines across the side faces
FRAME = 0.80         # the border frame's line, in face coordinates
BASE_STEPS = 32      # grid intervals across a face before refinement
FINE = 6             # extra grid lines across each groove


def axis_samples():
    """Face coordinates in [-1, 1]: a uniform grid plus fine lines across each groove."""
    s = {round(-1 + 2 * k / BASE_STEPS, 6) for k in range(BASE_STEPS + 1)}
    for c in (-FRAME, FRAME) + PLANKS:
        for k in range(FINE + 1):
            s.add(round(c - WIDTH + 2 * WIDTH * k / FINE, 6))
    return sorted(s)


def bump(t, centre):
    """Groove depth profile: a smooth pressed channel of half width WIDTH, 0 outside it."""
    x = (t - centre) / WIDTH
    return (1 - x * x) ** 2 if abs(x) < 1 else 0.0


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "ribbed_crate.obj")
    ts = axis_samples()
    inner = HALF - RADIUS
    # (normal axis, t axis, b axis, sign) with t x b = sign * e_n: counter-clockwise outside.
    faces = [(0, 1, 2, 1), (0, 2, 1, -1), (1, 2, 0, 1), (1, 0, 2, -1), (2, 0, 1, 1), (2, 1, 0, -1)]
    index = {}
    verts = []
    tris = []
    for n, ta, ba, sign in faces:
        ids = []
        for u in ts:
            row = []
            for v in ts:
                p = [0.0, 0.0, 0.0]
                p[n] = sign * HALF
                p[ta] = u * HALF
                p[ba] = v * HALF
                q = [min(max(c, -inner), inner) for c in p]
                d = [a - b for a, b in zip(p, q)]
                ln = math.sqrt(sum(c * c for c in d))
                nrm = [c / ln for c in d]
                pos = [qc + RADIUS * nc for qc, nc in zip(q, nrm)]
                # Grooves: the frame on every face, the planks on the four sides (along y).
                g = max(bump(abs(u), FRAME), bump(abs(v), FRAME))
                if n != 1:
                    y = u if ta == 1 else v
                    g = max(g, max(bump(y, c) for c in PLANKS))
                pos = [pc - DEPTH * g * nc for pc, nc in zip(pos, nrm)]
                key = tuple(round(c, 6) for c in pos)
                if key not in index:
                    index[key] = len(verts)
                    verts.append(pos)
                row.append(index[key])
            ids.append(row)
        for i in range(len(ts) - 1):
            for j in range(len(ts) - 1):
                a, b, c, d = ids[i][j], ids[i + 1][j], ids[i + 1][j + 1], ids[i][j + 1]
                tris.append((a, b, c))
                tris.append((a, c, d))
    with open(out, "w") as f:
        f.write("# pbdeform examples/meshes/make_ribbed_crate.py: 50 cm rounded crate, pressed planks and frame, "
                "%d vertices, %d triangles\n" % (len(verts), len(tris)))
        f.write("o ribbed_crate\n")
        for p in verts:
            f.write("v %.4f %.4f %.4f\n" % tuple(p))
        for a, b, c in tris:
            f.write("f %d %d %d\n" % (a + 1, b + 1, c + 1))
    print("%s: %d vertices, %d triangles" % (out, len(verts), len(tris)))


if __name__ == "__main__":
    main()
