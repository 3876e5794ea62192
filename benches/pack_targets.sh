#!/usr/bin/env bash
# Benchmark of `generate --method pack` (the periodic cell, the default protocol) against
# its targets at 100^3: the three built-in cements at w/c 0.25, 0.30, 0.40, 0.50, 0.60 (the
# range of real pastes) with their
# built-in cell tables, mono r = 9 at three solid fractions, and an unseen PSD
# (Rosin-Rammler x0 = 15 um, n = 1.1, tail folded at 40 um) calibrated on the fly into a fresh cache folder
# (its first run includes the calibration, its second reuses the cached table).
# Per run: target vs achieved solid fraction and w/c, stages, cof predicted by the table
# and used, seconds, peak RSS.
#   cargo build --release && bash benches/pack_targets.sh [OUT_DIR] > table.md
# PROTOCOL=bed runs the same jobs with --protocol bed (the walled bed cut to the box).
set -euo pipefail
BIN=${CEMPACK:-target/release/cempack}
OUT=${1:-/tmp/cempack-pack-targets}
PROTOCOL=${PROTOCOL:-cell}
mkdir -p "$OUT"
CACHE="$OUT/cache-$$"
rm -rf "$CACHE"
echo "| job | target | solid fraction target | achieved | miss | w/c target | w/c | stages | cof predicted | cof used | table | wall s | CPU s | peak RSS MB |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
run() {
  local name=$1; shift
  local label=$1; shift
  local dir="$OUT/$name-$(echo "$label" | tr ' /' '__')"
  /usr/bin/time -f "%e %U %M" -o "$dir.time" "$BIN" generate --method pack --protocol "$PROTOCOL" --size 100 \
    --calibration-cache "$CACHE" --out "$dir" --force --quiet "$@" 2> "$dir.err" \
    || { echo "| $name | $label | failed: $(tail -1 "$dir.err") |"; return; }
  read -r wall cpu rss < "$dir.time"
  python3 - "$dir/microstructure.json" "$name" "$label" "$wall" "$cpu" "$rss" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); p = s["packing"]
t, a = s["solid_fraction_target"], s["solid_fraction"]
wct = s["config"].get("wc")
wct = f"{wct:.2f}" if isinstance(wct, (int, float)) else "-"
table = p.get("table") or "-"
print(f"| {sys.argv[2]} | {sys.argv[3]} | {t:.4f} | {a:.4f} | {abs(a - t):.4f} | {wct} | {s['wc_ratio']:.4f} | {len(p['rounds'])} | {p['cof_predicted']:.3f} | {p['cof_used']:.3f} | {table} | {float(sys.argv[4]):.1f} | {float(sys.argv[5]):.1f} | {int(sys.argv[6]) / 1000:.0f} |")
PY
}
MONO=(--psd-model mono --diameter-um 18 --digitisation paper)
for sf in 0.40 0.50 0.58; do run mono-r9 "solid fraction $sf" "${MONO[@]}" --solid-fraction "$sf"; done
for c in cement140 cement141 cement152; do
  for wc in 0.25 0.30 0.40 0.50 0.60; do run "$c" "w/c $wc" --psd "$c" --wc "$wc"; done
done
RR=(--psd-model rosin-rammler --x0-um 15 --n 1.1 --max-diameter-um 40)
run rosin-rammler "w/c 0.40 (calibrates)" "${RR[@]}" --wc 0.40
run rosin-rammler "w/c 0.40 (cached)" "${RR[@]}" --wc 0.40
run rosin-rammler "w/c 0.50" "${RR[@]}" --wc 0.50
