#!/usr/bin/env bash
# Benchmark of `generate --method pack` with the built-in tables: three targets per table
# at 100^3, target vs achieved solid fraction, rounds, cof, seconds, peak RSS.
#   cargo build --release && bash benches/pack_targets.sh [OUT_DIR] > table.md
set -euo pipefail
BIN=${CEMPACK:-target/release/cempack}
OUT=${1:-/tmp/cempack-pack-targets}
mkdir -p "$OUT"
echo "| table | target | solid fraction target | achieved | miss | rounds | cof used | wall s | CPU s | peak RSS MB |"
echo "|---|---|---|---|---|---|---|---|---|---|"
run() {
  local name=$1; shift
  local label=$1; shift
  local dir="$OUT/$name-$(echo "$label" | tr ' /' '__')"
  /usr/bin/time -f "%e %U %M" -o "$dir.time" "$BIN" generate --method pack --size 100 --out "$dir" --force --quiet "$@" 2> "$dir.err" || { echo "| $name | $label | failed: $(tail -1 "$dir.err") |"; return; }
  read -r wall cpu rss < "$dir.time"
  python3 - "$dir/microstructure.json" "$name" "$label" "$wall" "$cpu" "$rss" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); p = s["packing"]
t, a = s["solid_fraction_target"], s["solid_fraction"]
print(f"| {sys.argv[2]} | {sys.argv[3]} | {t:.4f} | {a:.4f} | {abs(a - t):.4f} | {len(p['rounds'])} | {p['cof_used']:.3f} | {float(sys.argv[4]):.0f} | {float(sys.argv[5]):.0f} | {int(sys.argv[6]) / 1000:.0f} |")
PY
}
MONO=(--psd-model mono --diameter-um 18 --digitisation paper)
for sf in 0.40 0.50 0.58; do run mono-r9 "solid fraction $sf" "${MONO[@]}" --solid-fraction "$sf"; done
for c in cement140 cement141 cement152; do
  for wc in 0.30 0.35 0.40; do run "$c" "w/c $wc" --psd "$c" --wc "$wc"; done
done
