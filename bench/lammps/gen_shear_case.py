#!/usr/bin/env python3
"""Deterministic dense polydisperse packing for the LAMMPS shear reference case.

Writes a LAMMPS data file (atom_style sphere) for grains of the paper's types 1-6
(Table I diameters; the masses are set by the LAMMPS input with `set type N mass m`,
the density column here is only a placeholder consistent with them) in the shear cell
[0,L)^2 x [0,L] (periodic x, y; walls at z = 0 and z = L).

Method (pure Python, no dependencies):
  1. counts per type by SPEC's weight rule for types 1-6 at volume fraction phi;
  2. random centres (seeded), radii scaled down to s*R;
  3. grow s to 1 while relaxing every overlap beyond a small allowed one (pairs:
     c_pair * R*, walls: c_wall * R): each such pair is pushed apart along its normal,
     walls push grains back in. Grains that meet while growing end up overlapping by
     about the allowed amount, so the packing has many small contacts, pair and wall;
  4. relax at s = 1 until no overlap exceeds the allowed one by more than 1e-4 R*
     (the final overlaps are counted and reported);
  5. velocities uniform in [-v0, v0]^3, spins uniform in [-w0, w0]^3;
  6. the packing is translated in x and y (periodic) so that the fastest grain along +x
     starts cross_gap below x = L and the fastest along +y cross_gap below y = L: they
     cross the periodic boundary early in the run.

Usage: python3 gen_shear_case.py [--L 14] [--phi 0.55] [--seed 7] [--out shear_ref.data]
"""

import argparse
import math
import random

# Table I: type -> (diameter, mass, weight %)
TABLE = {
    1: (1.0, 1.0, 0.3),
    2: (1.23, 2.504, 1.5),
    3: (1.944, 5.161, 4.7),
    4: (2.212, 4.12, 55.4),
    5: (3.998, 41.85, 27.0),
    6: (4.269, 48.16, 10.8),
}


def counts(L, phi):
    vol = {t: math.pi * d ** 3 / 6.0 for t, (d, m, w) in TABLE.items()}
    per_weight = sum(w / 100.0 / m * vol[t] for t, (d, m, w) in TABLE.items())
    W = phi * L ** 3 / per_weight
    return {t: max(0, round(W * w / 100.0 / m)) for t, (d, m, w) in TABLE.items()}


def minimg(d, L):
    if d > 0.5 * L:
        d -= L
    elif d < -0.5 * L:
        d += L
    return d


class Cells:
    """Cell list in x, y (periodic) and z for the pair search."""

    def __init__(self, L, size):
        self.n = max(1, int(L / size))
        self.size = L / self.n
        self.L = L

    def key(self, p):
        n = self.n
        return (int(p[0] / self.size) % n, int(p[1] / self.size) % n,
                min(n - 1, max(0, int(p[2] / self.size))))

    def pairs(self, pos):
        n = self.n
        cells = {}
        for i, p in enumerate(pos):
            cells.setdefault(self.key(p), []).append(i)
        out = []
        for (cx, cy, cz), members in cells.items():
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dz in (-1, 0, 1):
                        z = cz + dz
                        if z < 0 or z >= n:
                            continue
                        other = cells.get(((cx + dx) % n, (cy + dy) % n, z))
                        if not other:
                            continue
                        for i in members:
                            for j in other:
                                if i < j:
                                    out.append((i, j))
        return sorted(set(out))


def relax(pos, rad, L, scale, c_pair, c_wall, cells, iters):
    """Moves grains to remove overlaps beyond the target ones; returns the max excess."""
    N = len(pos)
    worst = 0.0
    for _ in range(iters):
        disp = [[0.0, 0.0, 0.0] for _ in range(N)]
        worst = 0.0
        for i, j in cells.pairs(pos):
            ri, rj = scale * rad[i], scale * rad[j]
            rstar = ri * rj / (ri + rj)
            d = [minimg(pos[i][k] - pos[j][k], L) if k < 2 else pos[i][k] - pos[j][k]
                 for k in range(3)]
            r = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
            excess = (ri + rj - c_pair * rstar) - r
            if excess > 0.0:
                worst = max(worst, excess / rstar)
                # split by inverse size so that small grains move more
                wi = rj / (ri + rj)
                wj = ri / (ri + rj)
                for k in range(3):
                    u = d[k] / r
                    disp[i][k] += 0.5 * excess * u * wi * 2.0 * 0.55
                    disp[j][k] -= 0.5 * excess * u * wj * 2.0 * 0.55
        for i in range(N):
            ri = scale * rad[i]
            lo = ri - c_wall * ri
            hi = L - ri + c_wall * ri
            for k in range(3):
                pos[i][k] += disp[i][k]
            if pos[i][2] < lo:
                worst = max(worst, (lo - pos[i][2]) / ri)
                pos[i][2] = lo
            if pos[i][2] > hi:
                worst = max(worst, (pos[i][2] - hi) / ri)
                pos[i][2] = hi
            pos[i][0] %= L
            pos[i][1] %= L
        if worst < 1e-4:
            break
    return worst


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--L", type=float, default=14.0)
    ap.add_argument("--phi", type=float, default=0.55)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--v0", type=float, default=0.5)
    ap.add_argument("--w0", type=float, default=0.5)
    ap.add_argument("--c-pair", type=float, default=0.006,
                    help="allowed pair overlap / R* at rest")
    ap.add_argument("--c-wall", type=float, default=0.006,
                    help="allowed wall overlap / R at rest")
    ap.add_argument("--cross-gap", type=float, default=2e-4,
                    help="start distance below x = L (y = L) of the fastest grain along +x (+y)")
    ap.add_argument("--out", default="shear_ref.data")
    a = ap.parse_args()
    L = a.L
    rng = random.Random(a.seed)
    n_by_type = counts(L, a.phi)
    types = [t for t in sorted(n_by_type) for _ in range(n_by_type[t])]
    rng.shuffle(types)
    rad = [0.5 * TABLE[t][0] for t in types]
    N = len(types)
    pos = [[rng.uniform(0, L), rng.uniform(0, L), rng.uniform(0.5 * r, L - 0.5 * r)]
           for r in rad]
    cells = Cells(L, max(rad) * 2.0 + 0.1)
    # grow
    s = 0.5
    while s < 1.0:
        s = min(1.0, s + 0.01)
        relax(pos, rad, L, s, a.c_pair, a.c_wall, cells, 40)
    worst = relax(pos, rad, L, 1.0, a.c_pair, a.c_wall, cells, 4000)
    # statistics at the true radii
    n_pair, max_ov = 0, 0.0
    for i, j in cells.pairs(pos):
        d = [minimg(pos[i][k] - pos[j][k], L) if k < 2 else pos[i][k] - pos[j][k]
             for k in range(3)]
        r = math.sqrt(sum(x * x for x in d))
        ov = rad[i] + rad[j] - r
        if ov > 0:
            n_pair += 1
            rstar = rad[i] * rad[j] / (rad[i] + rad[j])
            max_ov = max(max_ov, ov / rstar)
    n_wall, max_w = 0, 0.0
    for i in range(N):
        for zw in (0.0, L):
            ov = rad[i] - abs(pos[i][2] - zw)
            if ov > 0:
                n_wall += 1
                max_w = max(max_w, ov / rad[i])
    # velocities and spins
    vel = [[rng.uniform(-a.v0, a.v0) for _ in range(3)] + [rng.uniform(-a.w0, a.w0) for _ in range(3)]
           for _ in range(N)]
    # translate the (periodic) packing in x and y so that the fastest grain along +x
    # starts just below x = L and the fastest along +y just below y = L: they cross the
    # periodic boundary early in the run (exercises position wrapping)
    for k in (0, 1):
        fast = max(range(N), key=lambda i: vel[i][k])
        shift = (L - a.cross_gap) - pos[fast][k]
        for p in pos:
            p[k] = (p[k] + shift) % L
        pos[fast][k] = L - a.cross_gap
    solid = sum(math.pi * (2 * r) ** 3 / 6 for r in rad)
    info = (f"N={N} counts={[n_by_type[t] for t in sorted(n_by_type)]} phi={solid / L**3:.4f} "
            f"pair contacts={n_pair} (max overlap/R* {max_ov:.4g}) "
            f"wall contacts={n_wall} (max overlap/R {max_w:.4g}) relax residual {worst:.3g}")
    print(info)
    with open(a.out, "w") as f:
        f.write(f"# dem shear reference case: gen_shear_case.py --L {L} --phi {a.phi} "
                f"--seed {a.seed}; {info}\n\n")
        f.write(f"{N} atoms\n6 atom types\n\n")
        f.write(f"0 {L!r} xlo xhi\n0 {L!r} ylo yhi\n0 {L!r} zlo zhi\n\n")
        f.write("Atoms # sphere\n\n")
        for i in range(N):
            t = types[i]
            d, m, _ = TABLE[t]
            rho = m / (math.pi * d ** 3 / 6.0)
            f.write(f"{i + 1} {t} {d!r} {rho!r} {pos[i][0]!r} {pos[i][1]!r} {pos[i][2]!r}\n")
        f.write("\nVelocities\n\n")
        for i in range(N):
            f.write(f"{i + 1} " + " ".join(repr(x) for x in vel[i]) + "\n")


if __name__ == "__main__":
    main()
