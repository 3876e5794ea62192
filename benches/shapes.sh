#!/usr/bin/env bash
# Real-shape grains against spheres: the same generate job run alternately
# (sphere, shape, sphere, shape, ...) so that a shared machine's noise falls on both;
# wall seconds and peak resident memory of each run, then the medians and the ratio.
#   benches/shapes.sh BIN RUNS [GENERATE ARGS...]
# e.g. benches/shapes.sh target/release/cempack 5                (the default job)
#      benches/shapes.sh target/release/cempack 5 --method rsa   (both by RSA)
set -euo pipefail
bin=$(realpath "$1"); runs=$2; shift 2
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
one() { # LABEL EXTRA...
  local label=$1; shift
  rm -rf "$work/out"
  /usr/bin/time -f "%e %M" -o "$work/t" "$bin" generate -q "$@" --out "$work/out" >/dev/null 2>"$work/err" \
    || { cat "$work/err" >&2; exit 1; }
  cat "$work/t" >> "$work/$label.txt"
  echo "$label $(cat "$work/t")"
}
for i in $(seq "$runs"); do
  one sphere "$@"
  one shape --shape cement140 "$@"
done
python3 - "$work" <<'PY'
import statistics, sys
rows = {k: [tuple(map(float, l.split())) for l in open(f"{sys.argv[1]}/{k}.txt")] for k in ("sphere", "shape")}
med = {k: (statistics.median(r[0] for r in v), statistics.median(r[1] for r in v) / 1024) for k, v in rows.items()}
for k, (s, m) in med.items():
    print(f"{k}: median {s:.2f} s, {m:.0f} MB peak over {len(rows[k])} runs")
print(f"shape / sphere: {med['shape'][0] / med['sphere'][0]:.2f}x time, {med['shape'][1] / med['sphere'][1]:.2f}x memory")
PY
