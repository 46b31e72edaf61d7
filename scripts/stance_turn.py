#!/usr/bin/env python3
"""How far each foot turns on the ground while it alone carries the body.

Reads a trace CSV of `biomim walk RUN --trace T.csv` and prints, per foot, the number of single
stances from FROM_S seconds on and the median and largest turn of that foot's heading over one
(|last - first|, unwrapped). Single stance: that foot's load above 5 % of the body weight and
the other's below (README, "The walk weaves and pivots on its feet", session 10's rule).

    scripts/stance_turn.py T.csv [FROM_S]      (default FROM_S: 5)
"""
import csv
import math
import statistics
import sys


def unwrap(a):
    out, off = [a[0]], 0.0
    for p, q in zip(a, a[1:]):
        d = q - p
        if d > math.pi:
            off -= 2 * math.pi
        elif d < -math.pi:
            off += 2 * math.pi
        out.append(q + off)
    return out


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    path, from_s = sys.argv[1], float(sys.argv[2]) if len(sys.argv) == 3 else 5.0
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        sys.exit(f"{path}: {e.strerror}")
    need = ["time_s", "load_r", "load_l", "foot_r_yaw_rad", "foot_l_yaw_rad"]
    missing = [c for c in need if rows and c not in rows[0]]
    if not rows or missing:
        sys.exit(f"{path}: not a `biomim walk --trace` CSV (missing columns {missing or need})")
    t = [float(r["time_s"]) for r in rows]
    for side, other in (("r", "l"), ("l", "r")):
        yaw = unwrap([float(r[f"foot_{side}_yaw_rad"]) for r in rows])
        single = [float(r[f"load_{side}"]) > 0.05 and float(r[f"load_{other}"]) < 0.05 for r in rows]
        turns, start = [], None
        for k, on in enumerate(single + [False]):
            if on and start is None:
                start = k
            elif not on and start is not None:
                if t[start] >= from_s and k - start >= 2:
                    turns.append(abs(yaw[k - 1] - yaw[start]))
                start = None
        if not turns:
            print(f"foot {side}: no single stance from {from_s:g} s on")
            continue
        print(f"foot {side}: {len(turns)} single stances from {from_s:g} s on, turn median "
              f"{math.degrees(statistics.median(turns)):.1f}°, largest {math.degrees(max(turns)):.1f}°")


if __name__ == "__main__":
    main()
