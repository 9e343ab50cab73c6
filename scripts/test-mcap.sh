#!/usr/bin/env bash
# run.mcap read by real readers: makes a virtual environment with the `mcap`,
# `mcap-protobuf-support` and `foxglove-schemas-protobuf` packages from PyPI, records runs with
# `skein run --mcap` and checks each with scripts/check_mcap.py (every message decoded, channels,
# counts and time ranges against trajectory.csv and events.jsonl).
#
# Usage: scripts/test-mcap.sh [SCENARIO...]   (default: paper, regions and forest16)
set -euo pipefail
cd "$(dirname "$0")/.."
venv="target/mcap-venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q "mcap>=1.2,<2" "mcap-protobuf-support>=0.5,<1" "foxglove-schemas-protobuf>=0.3,<1"
scenarios=("$@")
[ ${#scenarios[@]} -gt 0 ] || scenarios=(scenarios/paper.toml scenarios/regions.toml scenarios/forest16.toml)
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
cargo build --release -q
for sc in "${scenarios[@]}"; do
  name="$(basename "$sc" .toml)"
  ./target/release/skein run "$sc" --mcap --quiet --out "$out/$name"
  echo "== $name: $(du -h "$out/$name/run.mcap" | cut -f1) run.mcap"
  "$venv/bin/python" scripts/check_mcap.py "$out/$name"
done
