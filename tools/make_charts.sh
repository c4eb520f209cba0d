#!/usr/bin/env bash
# Regenerate every speed-against-accuracy chart embedded in the docs (docs/figures/*.png):
#   docs/figures/profiles_speed_accuracy.png   tools/bench_profiles.py --docs     (docs/physics.md §7)
#   docs/figures/gather_speed_accuracy.png     tools/bench_gather.py --sweep --docs (docs/gather.md §5)
#   docs/figures/prepass_speed_accuracy.png    tools/bench_prepass.py --docs     (the prepass on the demo head)
# Sets up the Blender 5.3 environment on first use (tools/setup_env.sh 53), runs the three benchmarks one
# after the other (never in parallel: they time themselves) and prints where each chart went. The tables
# and CSVs go to out/bench/ and the logs to out/bench/make_charts_*.log. About 10 minutes on 2 cores (the prepass's
# 504k-sample reference run is 2-3 minutes of it).
# Usage: tools/make_charts.sh     (SWISS_SSS_GATHER_SIZES / SWISS_SSS_GATHER_REPEAT override the gather
#                                  benchmark's sizes, default 10000,100000,1000000, and repeats, default 2)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
tools/setup_env.sh 53
py=.venv/bpy53/bin/python
mkdir -p out/bench docs/figures
start=$(date +%s)

step() {   # $1 = name, rest = command; the output goes to the terminal and to out/bench/make_charts_<name>.log
  local name="$1"; shift
  local t0; t0=$(date +%s)
  echo "=== [make_charts] $name: $* (load average $(cut -d' ' -f1 /proc/loadavg 2>/dev/null || echo ?))"
  timeout 1800 "$@" 2>&1 | tee "out/bench/make_charts_$name.log"
  echo "=== [make_charts] $name done in $(( $(date +%s) - t0 )) s"
}

step profiles "$py" tools/bench_profiles.py --docs
# --repeat 2 (the benchmark's default is 3): the sweep's brute-force and small-bound runs at 80k samples
# dominate; with 3 repeats the gather step alone took 8 minutes on the loaded 2-core machine.
step gather "$py" tools/bench_gather.py --sweep --docs --sizes "${SWISS_SSS_GATHER_SIZES:-10000,100000,1000000}" \
  --repeat "${SWISS_SSS_GATHER_REPEAT:-2}"
step prepass "$py" tools/bench_prepass.py --docs

echo
echo "[make_charts] charts (all in $(( $(date +%s) - start )) s):"
for f in profiles_speed_accuracy gather_speed_accuracy prepass_speed_accuracy; do
  echo "  docs/figures/$f.png   ($(date -r "docs/figures/$f.png" '+%Y-%m-%d %H:%M:%S'))"
done
echo "  tables and CSVs: out/bench/ (profiles.csv, gather.csv, prepass.csv, ...); logs: out/bench/make_charts_*.log"
