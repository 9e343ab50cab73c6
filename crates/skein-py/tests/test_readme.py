"""The README's "From Python" snippets run as written (the plot with matplotlib's Agg backend
when matplotlib is installed)."""

import os
import re

import pytest

from conftest import REPO


def snippets():
    text = (REPO / "README.md").read_text()
    section = text.split("## From Python", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_readme_has_the_snippets():
    assert len(snippets()) == 2


def test_the_readme_snippets_run(monkeypatch):
    grow, run_and_plot = snippets()
    monkeypatch.chdir(REPO)
    scope = {}
    exec(compile(grow, "README.md (grow a region)", "exec"), scope)
    assert scope["region"].contains([1.0, 2.0, 1.0]) and not scope["region"].contains([2.0, 2.0, 1.0])
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    exec(compile(run_and_plot, "README.md (run and plot)", "exec"), scope)
    assert scope["run"].success
    plt = scope["plt"]
    assert len(plt.gca().lines) == 4
    if os.environ.get("SKEIN_ARTEFACTS"):
        os.makedirs(os.environ["SKEIN_ARTEFACTS"], exist_ok=True)
        plt.savefig(os.path.join(os.environ["SKEIN_ARTEFACTS"], "readme-python-plot.png"))
    plt.close("all")
