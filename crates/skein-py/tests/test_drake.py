"""skein.iris beside Drake's Iris on the shared box scenes (scenarios/regions, copies of
../shared/peers/drake_iris/scenes), when pydrake is importable; skipped otherwise.

Drake runs with require_sample_point_is_contained = True (skein always keeps the seed) and the
obstacles as HPolyhedron boxes; both are timed in this one process (median CPU time)."""

import statistics
import time

import numpy as np
import pytest
import skein

from conftest import load_scene

REPEATS = 3


def test_skein_beside_drake(capsys):
    opt = pytest.importorskip("pydrake.geometry.optimization")
    lines, ratios = [], []
    for name in ["box6_3d", "box50_3d", "box6_4d", "box50_4d"]:
        scene = load_scene(name)
        d_dom = opt.HPolyhedron.MakeBox(scene["domain"]["min"], scene["domain"]["max"])
        d_obs = [opt.HPolyhedron.MakeBox(o["min"], o["max"]) for o in scene["obstacles"]]
        options = opt.IrisOptions()
        options.require_sample_point_is_contained = True
        s_obs = [skein.Box(o["min"], o["max"]) for o in scene["obstacles"]]
        s_dom = skein.Box(scene["domain"]["min"], scene["domain"]["max"])
        t_skein, t_drake, v_skein, v_drake = [], [], [], []
        for seed in scene["seed_points"]:
            seed = np.array(seed, dtype=float)
            ts, td = [], []
            for _ in range(REPEATS):
                c0 = time.process_time()
                r = skein.iris(s_obs, seed, s_dom)
                ts.append(time.process_time() - c0)
                c0 = time.process_time()
                p = opt.Iris(d_obs, seed, d_dom, options)
                td.append(time.process_time() - c0)
            assert r.contains(seed)
            t_skein.append(statistics.median(ts))
            t_drake.append(statistics.median(td))
            v_skein.append(r.volume)
            v_drake.append(p.MaximumVolumeInscribedEllipsoid().CalcVolume())
        ratio = float(np.exp(np.mean(np.log(np.array(v_skein) / np.array(v_drake)))))
        ratios.append(ratio)
        lines.append(
            f"{name}: skein {1e3 * np.mean(t_skein):.3f} ms, Drake {1e3 * np.mean(t_drake):.2f} ms per region "
            f"({np.mean(t_drake) / np.mean(t_skein):.0f}x); inscribed-ellipsoid volume skein/Drake {ratio:.3f} (geometric mean)"
        )
    with capsys.disabled():
        print("\n   skein.iris and Drake's Iris from Python, median CPU time over", REPEATS, "repeats:")
        for line in lines:
            print("     " + line)
    # The same algorithm with the same options: the same regions up to the solvers' tolerances.
    assert all(0.9 < r < 1.1 for r in ratios), lines
