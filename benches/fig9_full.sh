#!/usr/bin/env bash
# The four widest Weibull beds of the full-size Fig. 9 study (n 1.5 and 1.2, cof 0 and
# 0.7: 159 080 and 209 813 grains, 3.4-5.8 hours of run time each), run in pieces on
# machines that do not keep their files: the checkpoints of the beds in progress and the
# run files of the finished ones are kept, gzipped, in reports/fig9-full-state/.
#   cargo build --release && bash benches/fig9_full.sh run    # restore the state, go on (background it)
#   bash benches/fig9_full.sh save                             # copy the state back (into the repository)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${CEMPACK:-target/release/cempack}
OUT=runs/fig9full
STATE=reports/fig9-full-state
case "${1:-}" in
  run)
    mkdir -p "$OUT/runs"
    for f in "$STATE"/*.json.gz; do
      [ -e "$f" ] || continue
      dest="$OUT/runs/$(basename "$f" .gz)"
      # A newer file of this work tree (a run still going on) wins.
      [ "$dest" -nt "$f" ] || gunzip -c "$f" > "$dest"
    done
    exec nice -n 10 "$BIN" reproduce-paper --full --studies fig9 --case "n 1.5" --case "n 1.2" \
      --threads 2 --resume --out "$OUT"
    ;;
  save)
    mkdir -p "$STATE"
    for f in "$OUT"/runs/*.json; do
      [ -e "$f" ] || continue
      gzip -9 -n -c "$f" > "$STATE/$(basename "$f").gz"
    done
    # A run that finished since has no checkpoint any more.
    for f in "$STATE"/*.ckpt.json.gz; do
      [ -e "$f" ] || continue
      [ -e "$OUT/runs/$(basename "$f" .gz)" ] || rm -f "$f"
    done
    ls -l "$STATE"
    ;;
  *)
    echo "usage: $0 run|save" >&2
    exit 2
    ;;
esac
