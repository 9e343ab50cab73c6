#!/usr/bin/env bash
# The scale study of issue 21: the scaled forest (the `large` family's forest case, world
# lengths × √(N/16), 3 m field of view, grid + line + column templates, 8-neighbour graph) and
# the free-space grid (consensus only), one run per team size, one at a time, and a table of
# CPU s per simulated s, real-time factor, peak RSS, bytes per agent per cycle, the share of
# time in consensus flight (in formation), success, contacts and limit violations.
#
#   bash scripts/scale.sh [--agents "16 64 256"] [--duration 10] [--families "forest free"]
#                         [--max-rss-mb N] [--out DIR]
#
# --max-rss-mb makes a run whose peak RSS is above N MB fail the script (CI's memory cap).
# The runs' folders are kept in --out (default target/scale).
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
agents="16 64 256"; duration=10; families="forest free"; max_rss=""; out="$repo/target/scale"
while [ $# -gt 0 ]; do
  case "$1" in
    --agents) agents="$2"; shift 2 ;;
    --duration) duration="$2"; shift 2 ;;
    --families) families="$2"; shift 2 ;;
    --max-rss-mb) max_rss="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "scale.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
# The features of the README's main command (the default members), so nothing is rebuilt after it.
(cd "$repo" && cargo build --release --quiet && cargo build --release --quiet --example forest_case)
skein="$repo/target/release/skein"; gen="$repo/target/release/examples/forest_case"
mkdir -p "$out"
echo "| family | N | simulated s | CPU s per simulated s | real-time factor | peak RSS | bytes/agent/cycle | in consensus | success | contacts | violations |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
status=0
for fam in $families; do
  for n in $agents; do
    name="$fam$n"; sc="$out/$name.toml"
    case "$fam" in
      free) "$gen" "$n" 0 0 free > "$sc" ;;
      forest) if [ "$n" -le 16 ]; then "$gen" "$n" 2026 0 forest > "$sc"; else "$gen" "$n" 2026 0 large > "$sc"; fi ;;
      *) echo "scale.sh: family must be forest or free, got $fam" >&2; exit 2 ;;
    esac
    # The study's duration; pictures' region snapshots only within it.
    sed -i "s/^duration = .*/duration = $duration/; s/^plot_at = .*/plot_at = [0.0]/" "$sc"
    rm -rf "$out/$name"
    /usr/bin/time -f "%e %U %S %M" -o "$out/$name.time" "$skein" run "$sc" --out "$out/$name" --quiet
    read -r wall user sys rss_kb < "$out/$name.time"
    python3 - "$out/$name/summary.json" "$wall" "$user" "$sys" "$rss_kb" "$fam" "$n" <<'PY' || { echo "scale.sh: $name had a contact or a limit violation" >&2; status=1; }
import json, sys
s = json.load(open(sys.argv[1]))
wall, user, sysc, rss = (float(x) for x in sys.argv[2:6])
fam, n = sys.argv[6], sys.argv[7]
sim = s["sim_time"]
modes = s["time_in_mode"]
total = sum(modes.values()) or 1.0
print(f"| {fam} | {n} | {sim:.1f} | {(user + sysc) / sim:.3f} | {sim / wall:.2f} | {rss / 1024:.0f} MB | "
      f"{s['bytes_per_agent_per_cycle'] / 1e3:.1f} kB | {100 * modes.get('consensus', 0) / total:.0f} % | "
      f"{'yes' if s['success'] else 'no'} ({s['targets_reached']}/{s['targets_total']}) | {s['collisions'] + s['obstacle_contacts']} | {s['limit_violations']} |")
# Safety is not a matter of scale: a contact or a violation fails the study.
sys.exit(3 if s["collisions"] + s["obstacle_contacts"] + s["limit_violations"] > 0 else 0)
PY
    if [ -n "$max_rss" ] && [ $(( rss_kb / 1024 )) -gt "$max_rss" ]; then
      echo "scale.sh: $name used $(( rss_kb / 1024 )) MB, over the cap of $max_rss MB" >&2; status=1
    fi
  done
done
exit $status
