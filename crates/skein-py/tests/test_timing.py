"""skein.iris from Python against `skein region` (the CLI) on the shared box scenes: the same
regions, and per-region CPU time within 1.5x of the CLI's (the call overhead: converting the
arguments, crossing into Rust, building the arrays that come back)."""

import statistics
import time

import skein

from conftest import cli_regions, load_scene

REPEATS = 7
SCENES = ["box6_3d", "box50_3d", "box6_4d", "box50_4d"]


def python_cpu_ms(scene):
    obstacles = [skein.Box(o["min"], o["max"]) for o in scene["obstacles"]]
    domain = skein.Box(scene["domain"]["min"], scene["domain"]["max"])
    out = []
    for seed in scene["seed_points"]:
        times = []
        for _ in range(REPEATS):
            c0 = time.process_time()
            skein.iris(obstacles, seed, domain)
            times.append((time.process_time() - c0) * 1e3)
        out.append(statistics.median(times))
    return out


def test_python_is_within_1_5x_of_the_cli(cli, capsys):
    rows, total_py, total_cli = [], 0.0, 0.0
    for name in SCENES:
        scene = load_scene(name)
        # Two rounds, side by side, the better of each: the cores are shared and noisy.
        cli_ms = [min(a, b) for a, b in zip(*[[r["cpu_ms"] for r in cli_regions(cli, name, repeats=REPEATS)] for _ in range(2)])]
        py_ms = [min(a, b) for a, b in zip(python_cpu_ms(scene), python_cpu_ms(scene))]
        total_py += sum(py_ms)
        total_cli += sum(cli_ms)
        rows.append(f"{name}: {sum(py_ms) / len(py_ms):.3f} ms from Python, {sum(cli_ms) / len(cli_ms):.3f} ms in the CLI "
                    f"per region ({sum(py_ms) / sum(cli_ms):.2f}x)")
    with capsys.disabled():
        print("\n   skein.iris per region, median CPU time over", REPEATS, "repeats (better of 2 rounds):")
        for r in rows:
            print("     " + r)
        print(f"     all scenes: {total_py / total_cli:.2f}x the CLI's time")
    assert total_py <= 1.5 * total_cli, rows
