# %% [markdown]
# # Fig. 5 from Python: four learners inside the tube MPC on the circle with an ice patch
#
# The paper's Sec. VI-C experiment: two laps of a 6.37 m circle at 2 m/s; from vertex 100 (the
# start of lap 2) every turn-rate command is halved, like a patch of ice. Each learner drives
# several runs in a row (later runs learn from earlier ones). We drive the loop step by step from
# Python (`fastslow.run_closed_loop`, the loop of `fastslow run`), then plot the lateral error per
# vertex (mean ± 1 std over the runs, Fig. 5) and the RMS lateral error of each run (Fig. 6).
#
# Run: `pip install "./python[plot]"` then `python python/examples/fig5_from_python.py
# [--runs 8] [--out fig5.png] [--rust]` (`--rust` runs the same units through
# `fastslow.run_scenario("fig5")` instead: the same numbers, computed without the Python loop).

# %%
import argparse
import time

import numpy as np

import fastslow

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--runs", type=int, default=3, help="runs per learner (the paper: 8)")
parser.add_argument("--out", default="fig5_from_python.png", help="figure file")
parser.add_argument("--rust", action="store_true",
                    help="use run_scenario('fig5') instead (3 runs with --runs <= 3, else 8)")
args, _ = parser.parse_known_args()

LEARNERS = ["static", "fast", "longterm", "fastslow"]
BASE_SEED = 5  # fig5.toml's [seeds] base
ICE = {"from_vertex": 100, "omega_factor": 0.5}

# %% [markdown]
# ## The closed loops
# One learner object per learner lives across its runs; the controller is reset and a new
# simulator is made per run, seeded as the scenario seeds run `k`.

# %%
t0 = time.time()
per_run = {}  # learner -> list of (vertex, lateral_error) arrays, one per run
if args.rust:
    # fig5.toml's [quick] section keeps 3 runs; without it the paper's 8.
    runs, steps = fastslow.run_scenario("fig5", learners=LEARNERS, quick=args.runs <= 3)
    args.runs = int(runs["run"].max())
    for name in LEARNERS:
        per_run[name] = []
        for r in range(1, args.runs + 1):
            m = (steps["learner"] == name) & (steps["run"] == r) & (steps["replicate"] == 0)
            per_run[name].append((steps["vertex"][m], steps["lateral_error"][m]))
else:
    for name in LEARNERS:
        learner = fastslow.Learner(name)
        ctrl = fastslow.Controller("circle", desired_speed=2.0)
        per_run[name] = []
        for r in range(1, args.runs + 1):
            sim = fastslow.Simulator(
                "circle", {"disturbance": ICE}, seed=fastslow.run_seed(BASE_SEED, r)
            )
            log = fastslow.run_closed_loop(learner, ctrl, sim, desired_speed=2.0)
            per_run[name].append((log["vertex"], log["lateral_error"]))
            rms = float(np.sqrt(np.mean(log["lateral_error"] ** 2)))
            print(f"{name:9s} run {r}: RMS lateral error {rms:.3f} m, {len(log['k'])} steps")
print(f"closed loops: {time.time() - t0:.1f} s")

# %% [markdown]
# ## Per-vertex statistics
# Each run's lateral error is averaged per vertex, then mean ± std over the runs.

# %%
N_VERTICES = 201


def per_vertex(vertex, err):
    out = np.full(N_VERTICES, np.nan)
    for v in np.unique(vertex):
        if 0 <= v < N_VERTICES:
            out[v] = np.mean(err[vertex == v])
    return out


stats = {}
for name, rs in per_run.items():
    curves = np.vstack([per_vertex(v, e) for v, e in rs])
    stats[name] = (np.nanmean(curves, axis=0), np.nanstd(curves, axis=0))
    rms = [float(np.sqrt(np.mean(e**2))) for _, e in rs]
    print(f"{name:9s} RMS per run: " + ", ".join(f"{x:.3f}" for x in rms))

# %% [markdown]
# ## The figure

# %%
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    raise SystemExit('matplotlib is needed for the figure: pip install "./python[plot]"')

fig, (ax5, ax6) = plt.subplots(1, 2, figsize=(12, 4), gridspec_kw={"width_ratios": [2, 1]})
vx = np.arange(N_VERTICES)
for name, (mean, std) in stats.items():
    ax5.plot(vx, mean, label=name)
    ax5.fill_between(vx, mean - std, mean + std, alpha=0.2)
ax5.axvline(100, color="k", ls="--", lw=0.8)
ax5.text(101, ax5.get_ylim()[1] * 0.9, "ice: ω_cmd × 0.5", fontsize=8)
ax5.set_xlabel("vertex")
ax5.set_ylabel("lateral error (m)")
ax5.set_title(f"Fig. 5: mean ± 1 std over {args.runs} runs")
ax5.legend()
for name, rs in per_run.items():
    rms = [np.sqrt(np.mean(e**2)) for _, e in rs]
    ax6.plot(range(1, len(rms) + 1), rms, marker="o", label=name)
ax6.set_xticks(range(1, args.runs + 1))
ax6.set_xlabel("run")
ax6.set_ylabel("RMS lateral error (m)")
ax6.set_title("Fig. 6: RMS per run")
fig.tight_layout()
fig.savefig(args.out, dpi=120)
print(f"figure: {args.out}")
