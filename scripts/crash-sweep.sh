#!/usr/bin/env bash
# The crash sweep of issue 18: one in-process run of a scenario per (agent, instant), that
# agent's computer crashed at that instant (`skein run SCENARIO --crash ID@T`), and a line per
# run (agent, instant, the team's success, targets reached, contacts, closest pair), then the
# totals. Default: the paper, agents 1–4, every 1 s from 1 to 24 s (96 runs, about 3 minutes
# on one core here).
#
#   bash scripts/crash-sweep.sh [--scenario scenarios/paper.toml] [--agents "1 2 3 4"]
#                               [--times "1 2 ... 24"] [--out DIR]
#
# The runs' folders are kept in --out (default target/crash-sweep; only folders the script
# names crash-ID-T are written there). Needs python3 for reading summary.json.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
scenario="$repo/scenarios/paper.toml"; agents="1 2 3 4"; times="$(seq -s ' ' 1 24)"
out="$repo/target/crash-sweep"
while [ $# -gt 0 ]; do
  case "$1" in
    --scenario) scenario="$2"; shift 2 ;;
    --agents) agents="$2"; shift 2 ;;
    --times) times="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "crash-sweep.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
(cd "$repo" && cargo build --release --quiet)
skein="$repo/target/release/skein"
mkdir -p "$out"
echo "agent instant_s success targets contacts closest_pair_m"
for id in $agents; do
  for t in $times; do
    run="$out/crash-$id-$t"
    "$skein" run "$scenario" --crash "$id@$t" --out "$run" --quiet > /dev/null
    python3 - "$run/summary.json" "$id" "$t" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(sys.argv[2], sys.argv[3], s["success"], s["targets_reached"], s["collisions"], round(s["min_pair_distance"], 3))
PY
  done
done | tee "$out/sweep.txt"
awk '{n++; if ($3 == "True") ok++; c += $5} END {printf "%d of %d runs reached every target; %d contacts\n", ok, n, c}' "$out/sweep.txt"
