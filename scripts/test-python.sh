#!/usr/bin/env bash
# The Python package's test: a fresh virtual environment, numpy and pytest from PyPI, the
# package built from source exactly as the README says (`pip install ./crates/skein-py`, with
# maturin from PyPI as its build backend), then its pytest suite.
#
#   bash scripts/test-python.sh            # venv in target/py-venv (replaced every time)
#
# The build reuses the workspace's target/ folder, so after `cargo test --workspace --release`
# it compiles little more than the extension module. Set SKEIN_PY_EXTRA to install more
# (e.g. "pandas matplotlib") and SKEIN_PYTEST_ARGS to pass options to pytest.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
venv="$repo/target/py-venv"
rm -rf "$venv"   # target/ is cargo's and this script's; nothing else lives in py-venv
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check numpy pytest ${SKEIN_PY_EXTRA:-}
t0=$(date +%s)
"$venv/bin/pip" install --quiet --disable-pip-version-check "$repo/crates/skein-py"
echo "   pip install ./crates/skein-py: $(( $(date +%s) - t0 )) s"
cd "$repo"
"$venv/bin/python" -m pytest -q -rs crates/skein-py/tests ${SKEIN_PYTEST_ARGS:-}
