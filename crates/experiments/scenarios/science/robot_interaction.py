#!/usr/bin/env python3
"""Does fastslow's advantage grow on the Warthog? (issue #10 item 8, `robot-matched.toml`)

The claims of `robot-matched.toml` give each robot's advantage (`static` - `fastslow`, `fast` -
`fastslow`) with its CI; this script gives the difference of the advantages between the robots,
paired over replicates (the two robots of a replicate drive the same seeds), with a seeded 95 %
percentile-bootstrap CI, from the unit records of a finished run:

    python3 robot_interaction.py OUT/science-robot-matched/units [FROM_VERTEX] [RUNS]

Per unit and run: RMS lateral error of the steps at or after FROM_VERTEX (default 100), the
claims' filter; per replicate and learner: the mean over RUNS (default 2-3). Standard library
only, so it runs anywhere the results are.
"""
import glob
import json
import math
import os
import random
import re
import sys


def rms_from(run, v0):
    e = [x for x, v in zip(run["lateral_error"], run["vertex"]) if v >= v0]
    return math.sqrt(sum(x * x for x in e) / len(e)) if e else float("nan")


def boot_ci(xs, n=10000, seed=10):
    rng = random.Random(seed)
    means = sorted(sum(rng.choice(xs) for _ in xs) / len(xs) for _ in range(n))
    return means[int(0.025 * n)], means[int(0.975 * n) - 1]


def main():
    units = sys.argv[1]
    v0 = int(sys.argv[2]) if len(sys.argv) > 2 else 100
    lo, hi = (int(x) for x in (sys.argv[3] if len(sys.argv) > 3 else "2-3").split("-"))
    stat = {}  # (robot, replicate, learner) -> mean RMS over runs lo..hi
    for f in glob.glob(os.path.join(units, "*.json")):
        name = os.path.basename(f)
        robot = re.search(r"plant\.robot=([a-z]+)", name).group(1)
        rep = int(re.search(r"-r(\d+)\.json$", name).group(1))
        res = json.load(open(f))["result"]
        vals = [rms_from(r, v0) for r in res["runs"] if lo <= r["run"] <= hi]
        stat[(robot, rep, res["learner"])] = sum(vals) / len(vals)
    reps = sorted({k[1] for k in stat})
    print(f"RMS lateral error from vertex {v0}, runs {lo}-{hi}, n = {len(reps)} replicates")
    for robot in ("grizzly", "warthog"):
        means = {
            l: sum(stat[(robot, r, l)] for r in reps) / len(reps)
            for l in ("static", "fast", "fastslow")
        }
        print(robot, {l: round(m, 4) for l, m in means.items()})
    for other in ("static", "fast"):
        adv = {
            robot: [stat[(robot, r, other)] - stat[(robot, r, "fastslow")] for r in reps]
            for robot in ("grizzly", "warthog")
        }
        for robot, xs in adv.items():
            m = sum(xs) / len(xs)
            a, b = boot_ci(xs)
            rel = [x / stat[(robot, r, other)] for x, r in zip(xs, reps)]
            print(
                f"  {robot}: {other} - fastslow = {1e3 * m:+.1f} mm [{1e3 * a:+.1f}, {1e3 * b:+.1f}]"
                f" ({100 * sum(rel) / len(rel):+.1f} % of {other})"
            )
        d = [w - g for w, g in zip(adv["warthog"], adv["grizzly"])]
        m = sum(d) / len(d)
        a, b = boot_ci(d)
        print(
            f"  growth (warthog - grizzly) of {other} - fastslow: {1e3 * m:+.1f} mm"
            f" [{1e3 * a:+.1f}, {1e3 * b:+.1f}], {sum(x > 0 for x in d)} of {len(d)} replicates > 0"
        )


if __name__ == "__main__":
    main()
