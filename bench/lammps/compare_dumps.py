#!/usr/bin/env python3
"""Compares two LAMMPS dumps (columns id type radius mass x y z vx vy vz omegax omegay
omegaz fx fy fz tqx tqy tqz) frame by frame: worst relative deviation per 3-vector
(|a-b| / max(|a|,|b|)), positions by the minimum image of the difference (periodic x, y
of length --L), and the worst deviation relative to the frame's RMS of the quantity.

Usage: python3 compare_dumps.py A.dump B.dump [--L 14] [--every 1]
"""
import argparse
import math


def frames(path):
    with open(path) as f:
        lines = iter(f.read().splitlines())
    for line in lines:
        if line.startswith("ITEM: TIMESTEP"):
            step = int(next(lines))
            next(lines)
            n = int(next(lines))
            for _ in range(4):
                next(lines)
            header = next(lines).split()[2:]
            rows = {}
            for _ in range(n):
                vals = [float(x) for x in next(lines).split()]
                rows[int(vals[0])] = vals
            yield step, header, rows


QUANT = [("position", 4), ("velocity", 7), ("spin", 10), ("force", 13), ("torque", 16)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--L", type=float, default=14.0)
    ap.add_argument("--every", type=int, default=1)
    args = ap.parse_args()
    worst = {q: (0.0, None) for q, _ in QUANT}
    worst_rms = {q: 0.0 for q, _ in QUANT}
    fb = {s: r for s, _, r in frames(args.b)}
    for step, _, ra in frames(args.a):
        if step not in fb:
            continue
        rb = fb[step]
        line = [f"{step:6d}"]
        for q, c in QUANT:
            w = 0.0
            rms = math.sqrt(sum(sum(x * x for x in ra[i][c:c + 3]) for i in ra) / len(ra))
            wr = 0.0
            for i in ra:
                a, b = ra[i][c:c + 3], rb[i][c:c + 3]
                d = [a[k] - b[k] for k in range(3)]
                if q == "position":
                    for k in range(2):
                        d[k] -= args.L * round(d[k] / args.L)
                err = math.sqrt(sum(x * x for x in d))
                scale = max(math.sqrt(sum(x * x for x in a)), math.sqrt(sum(x * x for x in b)))
                rel = err / scale if scale > 0 else 0.0
                w = max(w, rel)
                wr = max(wr, err / rms if rms > 0 else 0.0)
                if rel > worst[q][0]:
                    worst[q] = (rel, (step, i))
            worst_rms[q] = max(worst_rms[q], wr)
            line.append(f"{q[:3]} {w:.2e}/{wr:.2e}")
        if step % args.every == 0:
            print("  ".join(line))
    print("worst per-vector relative deviation (step, id); worst relative to the RMS:")
    for q, _ in QUANT:
        print(f"  {q:9s} {worst[q][0]:.3e} at {worst[q][1]}   rms-relative {worst_rms[q]:.3e}")


if __name__ == "__main__":
    main()
