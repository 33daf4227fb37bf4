#!/usr/bin/env python3
"""Writes scenes/terrain.obj: the showcase's procedural terrain.

A height field over [-size, size]^2 made of a few octaves of seeded value noise, a shallow
valley along z so the fog pools in it, and per-vertex normals from central differences.
Pure Python, deterministic: the same arguments give the same bytes.

    python3 tools/make_terrain.py [--grid 80] [--size 10] [--seed 7] [-o scenes/terrain.obj]
"""
import argparse
import math


def hash01(ix, iz, seed):
    """A deterministic pseudo-random number in [0, 1) for a lattice point."""
    h = (ix * 374761393 + iz * 668265263 + seed * 2147483647) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    h ^= h >> 16
    return (h & 0xFFFFFF) / float(1 << 24)


def smooth(t):
    return t * t * (3.0 - 2.0 * t)


def value_noise(x, z, seed):
    ix, iz = math.floor(x), math.floor(z)
    fx, fz = smooth(x - ix), smooth(z - iz)
    a = hash01(ix, iz, seed)
    b = hash01(ix + 1, iz, seed)
    c = hash01(ix, iz + 1, seed)
    d = hash01(ix + 1, iz + 1, seed)
    return (a * (1 - fx) + b * fx) * (1 - fz) + (c * (1 - fx) + d * fx) * fz


def height(x, z, seed):
    h, amp, freq = 0.0, 1.0, 0.18
    for octave in range(5):
        h += amp * (value_noise(x * freq, z * freq, seed + octave) - 0.5)
        amp *= 0.5
        freq *= 2.0
    valley = 0.9 * math.exp(-(x * x) / 18.0)
    return 1.6 * h + 0.04 * x * x - valley


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=80, help="quads per side")
    ap.add_argument("--size", type=float, default=10.0, help="half extent, metres")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("-o", "--output", default="scenes/terrain.obj")
    args = ap.parse_args()

    n, s = args.grid, args.size
    step = 2.0 * s / n
    ys = [[height(-s + i * step, -s + j * step, args.seed) for i in range(n + 1)] for j in range(n + 1)]
    lines = [
        "# verity showcase terrain: tools/make_terrain.py --grid %d --size %g --seed %d" % (n, s, args.seed),
        "# %d vertices, %d triangles, y up, metres" % ((n + 1) ** 2, 2 * n * n),
    ]
    for j in range(n + 1):
        for i in range(n + 1):
            lines.append("v %.4f %.4f %.4f" % (-s + i * step, ys[j][i], -s + j * step))
    for j in range(n + 1):
        for i in range(n + 1):
            dx = (ys[j][min(i + 1, n)] - ys[j][max(i - 1, 0)]) / ((min(i + 1, n) - max(i - 1, 0)) * step)
            dz = (ys[min(j + 1, n)][i] - ys[max(j - 1, 0)][i]) / ((min(j + 1, n) - max(j - 1, 0)) * step)
            nx, ny, nz = -dx, 1.0, -dz
            ln = math.sqrt(nx * nx + ny * ny + nz * nz)
            lines.append("vn %.4f %.4f %.4f" % (nx / ln, ny / ln, nz / ln))
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i + 1
            b, c, d = a + 1, a + n + 1, a + n + 2
            # Counter-clockwise seen from +y (x right, z towards the viewer).
            lines.append("f %d//%d %d//%d %d//%d" % (a, a, c, c, d, d))
            lines.append("f %d//%d %d//%d %d//%d" % (a, a, d, d, b, b))
    with open(args.output, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
