#!/usr/bin/env bash
# Side-by-side comparison of skein's IRIS with Drake's `Iris` on the shared box scenes.
#
#   bash bench/peers/drake_iris.sh [PEER_DIR]
#
# PEER_DIR defaults to ../shared/peers/drake_iris (the measurement harness). Drake comes from
# PyPI into a virtual environment outside the repository ($SKEIN_PEER_VENV, default
# ~/.cache/skein-peer-venv); nothing else is downloaded. Both run in this one invocation, so the
# CPU-time ratios are measured side by side on the same machine state.
set -euo pipefail
repo="$(cd "$(dirname "$0")/../.." && pwd)"
peer="$(cd "${1:-$repo/../shared/peers/drake_iris}" && pwd)"
venv="${SKEIN_PEER_VENV:-$HOME/.cache/skein-peer-venv}"
repeats="${REPEATS:-7}"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import pydrake" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet drake numpy
fi
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
(cd "$repo" && cargo build --release --quiet)
scenes="box6_3d box50_3d box6_4d box50_4d"
for s in $scenes; do
  "$repo/target/release/skein" region "$repo/scenarios/regions/$s.json" --repeats "$repeats" --json "$out/skein_$s.json" > /dev/null
done
(cd "$peer" && "$venv/bin/python" bench_iris.py --config contain --reps H --repeats "$repeats" --json "$out/drake.json" > "$out/drake.log")
python3 "$repo/bench/peers/compare.py" "$out/drake.json" "$out"/skein_*.json
