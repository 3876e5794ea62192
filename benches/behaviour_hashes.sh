#!/usr/bin/env bash
# Behaviour hashes: SHA-256 of every output of a fixed list of commands, with the
# fields that hold timings, paths or the thread count removed from JSON records.
# Run it with two builds and diff the lists: a refactor must leave them equal.
#   benches/behaviour_hashes.sh BINARY WORKDIR > hashes.txt
set -euo pipefail
bin=$(realpath "$1"); work=$2
root=$(cd "$(dirname "$0")/.." && pwd)
rm -rf "$work"; mkdir -p "$work"; cd "$work"
export CEMPACK_CACHE="$work/cache"
run() { "$bin" "$@" -q >/dev/null 2>>stderr.txt; }
run generate --out default
run generate --method rsa --phase gypsum:0.05 --phase fly-ash:0.1 --clinker cement140 --size 60 --max-diameter-um 40 --seed 7 --out rsa
run pack --radius 3 --count 80 --size 24x24x60 --cof 0.7 --seed 3 --out bed
run calibrate --radius 3 --count 60 --size 24x24x60 --cofs 0,1 --seeds 2 --out calib
cat > plan.toml <<'PLAN'
seed = 11
replicates = 2
[generate]
method = "rsa"
size = "30"
max-diameter-um = 22
[sweep]
wc = [0.35, 0.5]
PLAN
run batch plan.toml --out study
mkdir -p conv
for f in vti vtk raw npy tiff; do "$bin" convert default/microstructure.img "conv/m.$f" --pimg default/microstructure.pimg >/dev/null 2>>stderr.txt || "$bin" convert default/microstructure.img "conv/m.$f" >/dev/null 2>>stderr.txt; done
"$bin" convert rsa/microstructure.particles.csv conv/p.vtp >/dev/null 2>>stderr.txt
# (batch manifests and job.json hold run times and hashes of files with run times: left out)
find . -type f ! -name stderr.txt ! -name plan.toml ! -name 'manifest.*' ! -name job.json ! -path './cache/*' | sort | while read -r f; do
  case "$f" in
    *.json) python3 "$root/benches/strip_timing.py" "$f" | sha256sum | sed "s|-|$f|" ;;
    *) sha256sum "$f" ;;
  esac
done
