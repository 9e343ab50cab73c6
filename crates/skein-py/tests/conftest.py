"""Shared fixtures: the repository, its scenes and scenarios, and the CLI built by cargo."""

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
SCENES = REPO / "scenarios" / "regions"
SCENARIOS = REPO / "scenarios"


def cli_path():
    """The `skein` binary the README's test command builds (target/release/skein), or
    $SKEIN_CLI."""
    p = Path(os.environ.get("SKEIN_CLI", REPO / "target" / "release" / "skein"))
    return p if p.is_file() and os.access(p, os.X_OK) else None


@pytest.fixture(scope="session")
def cli():
    p = cli_path()
    if p is None:
        pytest.skip("no skein binary: run `cargo build --release` (or set SKEIN_CLI)")
    return p


def load_scene(name):
    return json.loads((SCENES / f"{name}.json").read_text())


def cli_regions(cli, name, repeats=1):
    """`skein region SCENE --json` for one scene: the CLI's regions and times."""
    out = Path(os.environ.get("TMPDIR", "/tmp")) / f"skein-py-test-{os.getpid()}-{name}.json"
    try:
        subprocess.run(
            [str(cli), "region", str(SCENES / f"{name}.json"), "--repeats", str(repeats), "--json", str(out)],
            check=True,
            capture_output=True,
        )
        return json.loads(out.read_text())["regions"]
    finally:
        out.unlink(missing_ok=True)
