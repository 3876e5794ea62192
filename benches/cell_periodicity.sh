#!/usr/bin/env bash
# Seam-free evidence for the periodic cell (issue 23, reports/cell.md).
#
# For each seed, generates the default job (cement140, w/c 0.40) at each box size with
# the cell (`--method auto`, which packs with `--protocol cell`), with RSA (`--method rsa`)
# and with the box cut from a walled bed (`--method auto --protocol bed`), then computes
# from the written files, per axis, the wrap ratio and the seam statistic (width 10) with
# `examples/periodicity.rs` (cempack::analysis::periodicity), checks that every grain is
# whole (its digitised sphere, wrapped) and that the phase voxel counts equal the plan.
# One JSON line per image in $OUT/stats.jsonl, then the means over seeds per size and method.
#
# Usage: benches/cell_periodicity.sh            (SIZES="100 200" SEEDS="1 2 3")
#        SIZES=100 SEEDS="1 2" OUT=/tmp/x benches/cell_periodicity.sh
# Needs: cargo build --release --bin cempack --example periodicity (done here), python3.
# One run at a time (the machine has 2 cores shared with other work).
set -euo pipefail
cd "$(dirname "$0")/.."
SIZES=${SIZES:-"100 200"}
SEEDS=${SEEDS:-"1 2 3"}
METHODS=${METHODS:-"cell rsa bed"}
OUT=${OUT:-/tmp/cell_periodicity}
mkdir -p "$OUT"
cargo build --release --quiet --bin cempack --example periodicity
BIN=target/release/cempack
EX=target/release/examples/periodicity
: >"$OUT/stats.jsonl"
for size in $SIZES; do
  for seed in $SEEDS; do
    for m in $METHODS; do
      case $m in
        cell) args=(--method auto) ;;
        rsa) args=(--method rsa) ;;
        bed) args=(--method auto --protocol bed) ;;
      esac
      d="$OUT/$m-$size-s$seed"
      rm -rf "$d"
      t0=$(date +%s%N)
      "$BIN" generate --quiet --seed "$seed" --size "$size" "${args[@]}" --out "$d" 2>"$d.stderr"
      t1=$(date +%s%N)
      line=$("$EX" "$d")
      secs=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f", (b - a) / 1e9 }')
      echo "{\"label\":\"$m\",\"size\":$size,\"seed\":$seed,\"run_seconds\":$secs,\"stats\":$line}" |
        tee -a "$OUT/stats.jsonl"
      # keep the summary, drop the large voxel files
      rm -f "$d"/*.img "$d"/*.pimg
    done
  done
done
python3 - "$OUT/stats.jsonl" <<'EOF'
import json, statistics as st, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
groups = {}
for r in rows:
    groups.setdefault((r["size"], r["label"]), []).append(r)
print("size method seeds | wrap x y z (mean) | seam x y z (mean, width 10) | not whole | off plan | run s (median)")
for (size, label), g in sorted(groups.items()):
    w = [st.mean(r["stats"]["wrap_ratio"][k] for r in g) for k in range(3)]
    s = [st.mean(r["stats"]["seam"][k] for r in g) for k in range(3)]
    bad = sum(r["stats"]["grains_not_whole"] for r in g)
    off = sum(len(r["stats"]["phase_counts_off_plan"]) for r in g)
    t = st.median(r["run_seconds"] for r in g)
    print(f"{size} {label} {len(g)} | {w[0]:.3f} {w[1]:.3f} {w[2]:.3f} | "
          f"{s[0]:+.4f} {s[1]:+.4f} {s[2]:+.4f} | {bad} | {off} | {t:.1f}")
EOF
