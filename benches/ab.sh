#!/usr/bin/env bash
# A/B timing of two cempack builds, run alternately (A, B, A, B, ...) so that the noise
# of a shared machine falls on both: wall seconds, CPU seconds (user + system) and peak
# resident memory of each run, then the medians and the ratios B/A.
#   benches/ab.sh BIN_A BIN_B RUNS CASE [ENV_B]
# CASE: paper1 | paper2 (the paper's benchmark, pack --radius 9 --count 6000
#       --size 400x400x2300 --cof 0, on 1 or 2 threads), default (the default generate).
# ENV_B: extra environment for B only (e.g. CEMPACK_HUGE_PAGES=0).
set -euo pipefail
a=$(realpath "$1"); b=$(realpath "$2"); runs=$3; case_=$4; envb=${5:-}
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
args() {
  case "$case_" in
    paper1) echo "pack --radius 9 --count 6000 --size 400x400x2300 --cof 0 --threads 1 --no-image -q" ;;
    paper2) echo "pack --radius 9 --count 6000 --size 400x400x2300 --cof 0 --threads 2 --no-image -q" ;;
    default) echo "generate -q --force" ;;
    *) echo "unknown case $case_" >&2; exit 2 ;;
  esac
}
one() { # BIN LABEL ENV
  local out="$work/$2"; rm -rf "$out"
  # Builds before the flag renames took --box; both take the alias now, so the
  # baseline gets the spelling it knows.
  local a; a=$(args)
  [ "$2" = A ] && a=${a//--size/--box}
  env $3 /usr/bin/time -f "%e %M %U %S" -o "$work/t" "$1" $a --out "$out" >/dev/null 2>"$work/err" || { cat "$work/err" >&2; exit 1; }
  cat "$work/t"
}
: > "$work/A.txt"; : > "$work/B.txt"
for i in $(seq "$runs"); do
  one "$a" A "" >> "$work/A.txt"
  one "$b" B "$envb" >> "$work/B.txt"
done
python3 - "$work/A.txt" "$work/B.txt" "$case_" <<'PY'
import sys, statistics as s
a=[tuple(map(float,l.split())) for l in open(sys.argv[1])]
b=[tuple(map(float,l.split())) for l in open(sys.argv[2])]
ma=s.median(x[0] for x in a); mb=s.median(x[0] for x in b)
ra=s.median(x[1] for x in a)/1024; rb=s.median(x[1] for x in b)/1024
ca=s.median(x[2]+x[3] for x in a); cb=s.median(x[2]+x[3] for x in b)
print(f"{sys.argv[3]}: A wall {[x[0] for x in a]}  B wall {[x[0] for x in b]}")
print(f"{sys.argv[3]}: A cpu {[round(x[2]+x[3],2) for x in a]}  B cpu {[round(x[2]+x[3],2) for x in b]}")
print(f"{sys.argv[3]}: median wall A {ma:.2f} s, B {mb:.2f} s, B/A {mb/ma:.3f}; median CPU A {ca:.2f} s, B {cb:.2f} s, B/A {cb/ca:.3f}; peak RSS A {ra:.0f} MiB, B {rb:.0f} MiB")
PY
