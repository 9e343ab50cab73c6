"""skein from Python, notebook style: grow a region, plan in it, run the paper's experiment and
look at it. Run it from the repository's root after `pip install ./crates/skein-py`:

    python examples/python/quickstart.py            # with matplotlib installed it saves a figure

Each block below is a notebook cell.
"""

import sys
from pathlib import Path

import numpy as np

import skein

repo = Path(__file__).resolve().parents[2]

# %% 1. A convex obstacle-free region beside two pillars (IRIS, in 3-D).
room = skein.Box([0, 0, 0], [6, 4, 2])
pillars = [skein.Box([2.0, 0.0, 0.0], [2.4, 1.6, 2.0]), skein.Box([3.6, 2.2, 0.0], [4.0, 4.0, 2.0])]
region = skein.iris(pillars, [3.0, 2.0, 1.0], room, remove_redundant=True)
print(f"region: {region.b.size} faces, inscribed ellipsoid {region.volume:.2f} m³, {region.iterations} iterations")

# %% 2. The virtual leader's MPC inside it, limits (v, a, j) = (1 m/s, 2 m/s², 4 m/s³).
plan = skein.plan_leader([3.0, 2.0, 1.0], [5.5, 3.5, 1.0], (1.0, 2.0, 4.0), region, horizon=3.0)
samples = plan.sample(0.01)
print(f"leader plan: {plan.status}, ends at {np.round(samples['p'][-1], 3)}, "
      f"max |v|/v_max {plan.check['speed_ratio']:.3f}, region violation {plan.check['region_violation']:.2e} m")

# %% 3. The paper's experiment (scenarios/paper.toml), kept in memory.
run = skein.run(repo / "scenarios" / "paper.toml")
s = run.summary
print(f"paper: success={run.success}, targets {s['targets_reached']}/{s['targets_total']}, "
      f"closest pair {s['min_pair_distance']:.3f} m (2r = {s['collision_distance']:.3f} m), "
      f"{len(run.trajectory)} trajectory rows, {len(run.events)} events")
switches = [e for e in run.events if e["kind"] == "switch_started"]
print(f"formation switches started: {len(switches)}")

# %% 4. Look at it: the followers' paths from above (matplotlib, if installed).
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no figure (pip install matplotlib)")
    sys.exit(0)
fig, ax = plt.subplots(figsize=(6, 4))
for agent in sorted(set(run.trajectory["agent"]) - {0}):
    p = run.positions(agent)
    ax.plot(p[:, 0], p[:, 1], label=f"agent {agent}")
ax.set_xlabel("x (m)")
ax.set_ylabel("y (m)")
ax.set_aspect("equal")
ax.legend()
out = Path("paper-from-python.png")
fig.savefig(out, dpi=120, bbox_inches="tight")
print(f"wrote {out}")
