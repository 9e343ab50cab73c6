"""skein.run and skein.load: the same values as `skein run`'s files, in memory and from a
folder; dict scenarios; the GIL released during a run."""

import csv
import json
import subprocess
import threading
import time

import numpy as np
import pytest
import skein

from conftest import SCENARIOS

PAPER = SCENARIOS / "paper.toml"


@pytest.fixture(scope="module")
def paper():
    return skein.run(PAPER, reproducible=True)


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_the_paper_run_succeeds_safely(paper):
    s = paper.summary
    assert paper.success and s["targets_reached"] == s["targets_total"] == 4
    assert s["collisions"] == 0 and s["limit_violations"] == 0 and s["obstacle_contacts"] == 0
    assert paper.folder is None and paper.version == skein.__version__
    tr = paper.trajectory
    assert tr.dtype.names[:3] == ("t", "agent", "mode") and len(tr) > 1000
    assert set(np.unique(tr["agent"])) == {0, 1, 2, 3, 4}
    assert set(np.unique(paper.agent(0)["mode"])) <= {"leader", "leader_jump"}
    assert {"consensus", "switching"} <= set(np.unique(paper.agent(1)["mode"]))
    assert paper.positions(2).shape == (len(paper.agent(2)), 3)
    assert paper.events[0]["kind"] == "run_started" and all("t" in e and "kind" in e for e in paper.events)
    assert "paper" in repr(paper)


def test_the_run_is_the_clis_run_value_for_value(paper, cli, tmp_path):
    out = tmp_path / "cli"
    subprocess.run([str(cli), "run", str(PAPER), "--out", str(out), "--reproducible", "--quiet"], check=True)
    header, rows = read_csv(out / "trajectory.csv")
    tr = paper.trajectory
    assert header == list(tr.dtype.names) and len(rows) == len(tr)
    for name in tr.dtype.names:
        k = header.index(name)
        col = [r[k] for r in rows]
        if name == "mode":
            assert col == tr["mode"].tolist()
        elif name == "agent":
            assert [int(c) for c in col] == tr["agent"].tolist()
        else:
            assert np.array_equal(np.array([float(c) for c in col]), tr[name]), name
    assert json.loads((out / "summary.json").read_text()) == paper.summary
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert events == paper.events
    loaded = skein.load(out)
    assert np.array_equal(loaded.trajectory, tr) and loaded.summary == paper.summary and loaded.folder == out


def test_a_run_into_a_folder_reads_back_and_is_replaced_only_when_ours(paper, tmp_path):
    out = tmp_path / "run"
    r = skein.run(PAPER, out, reproducible=True)
    assert r.folder == out and (out / "summary.json").is_file() and (out / "topview.png").is_file()
    assert np.array_equal(r.trajectory, paper.trajectory) and r.summary == paper.summary
    skein.run(PAPER, out, reproducible=True)  # skein's folder: replaced
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "notes.txt").write_text("mine")
    with pytest.raises(skein.RunFolderError, match="refusing to replace it"):
        skein.run(PAPER, theirs)
    assert (theirs / "notes.txt").read_text() == "mine" and sorted(p.name for p in theirs.iterdir()) == ["notes.txt"]


def test_a_dict_scenario_changed_in_python():
    sc = skein.read_scenario(PAPER)
    assert sc["name"] == "paper"
    sc["simulation"]["duration"] = 10.0
    sc["regions"]["plot_at"] = [t for t in sc["regions"]["plot_at"] if t <= 10.0]
    a = skein.run(sc, reproducible=True)
    b = skein.run(dict(sc), reproducible=True)
    assert a.summary["sim_time"] == pytest.approx(10.0, abs=0.01)
    assert np.array_equal(a.trajectory, b.trajectory), "same scenario, same values"
    sc["simulation"]["seed"] += 1
    c = skein.run(sc, reproducible=True)
    assert c.events[0]["seed"] == sc["simulation"]["seed"]


def test_to_pandas():
    pd = pytest.importorskip("pandas")
    sc = skein.read_scenario(SCENARIOS / "free-space.toml")
    sc["simulation"]["duration"] = 1.0
    df = skein.run(sc).to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.columns[:3]) == ["t", "agent", "mode"]
    assert df["mode"].dtype.name == "category" and len(df) > 10


def test_the_gil_is_released_while_skein_runs():
    done = {}
    worker = threading.Thread(target=lambda: done.setdefault("run", skein.run(PAPER)))
    gaps, last = [], time.perf_counter()
    worker.start()
    t0 = time.perf_counter()
    while worker.is_alive():
        now = time.perf_counter()
        gaps.append(now - last)
        last = now
        sum(range(100))
    elapsed = time.perf_counter() - t0
    worker.join()
    assert done["run"].success and elapsed > 0.3, f"the run took {elapsed:.2f} s"
    # Holding the GIL for the run would stall this loop for about the whole run.
    assert max(gaps) < 0.5 * elapsed, f"the main thread stalled {max(gaps):.3f} s of {elapsed:.3f} s"
