#!/usr/bin/env bash
# The tier benchmark of BENCHMARKS.md (make bench-tiers): every planner row on every tier
# (standard problems 0-29, every committed hard and foreign problem; OMPL on fewer), seed 0,
# 20 s per run, in two processes of one torch thread each (one per core of a 2-core machine),
# then the node's planner (LCBiRRT-LPO, interval 5) alone at 60 s on the hard and foreign tiers;
# the tables into benchmarks/ and benchmarks/at_60s/. Long: hours on 2 cores (BENCHMARKS.md
# states the last run's).
# Resumable: rerun after a stop and each process keeps the runs already in its runs.csv.
# Usage: scripts/bench_tiers.sh [RUNS_DIR [a|b]]   (RUNS_DIR default bench_tiers/, not committed)
# Run scripts/setup.sh first (make bench-tiers does).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
runs=${1:-bench_tiers}
only=${2:-}  # a or b: that process's runs alone (e.g. on a core freed early), no report
lp=.venv/bin/lpo-planner
rows=(cbirrt2 precomputed_graph latent_sampling lcbirrt lcbirrt_lpo)
at_20s=(--time-limit 20 --resume --no-progress)
all=(--planner "${rows[@]}" "${at_20s[@]}")
orientation=panda_orientation
dual=(panda_dual panda_dual_orientation)
mkdir -p "$runs"

bench() {  # OUT ARGS...: one resumable bench run into RUNS_DIR/OUT
  local out=$1
  shift
  "$lp" bench "$@" --out "$runs/$out" >"$runs/$out.log" 2>&1
}

in_parallel() {  # FIRST SECOND: two commands (functions) at once; fails if either fails
  "$1" &
  local first=$!
  "$2" &
  local second=$! status=0
  wait "$first" || status=1
  wait "$second" || status=1
  if [ "$status" -ne 0 ]; then
    echo "a bench process failed: see $runs/*.log" >&2
    exit 1
  fi
}

# The two processes, balanced by the last run's times (the hard tier costs most).
group_a() {
  bench hard_a --tier hard --scenario "$orientation" panda_dual --problems 50 "${all[@]}"
  bench ompl_a --tier standard --scenario "$orientation" --planner ompl_rrtconnect \
    --problems 30 "${at_20s[@]}"
  bench foreign_a --tier foreign --scenario panda_dual_orientation --problems 50 "${all[@]}"
}
group_b() {
  bench hard_b --tier hard --scenario panda_dual_orientation --problems 50 "${all[@]}"
  bench standard --tier standard --problems 30 "${all[@]}" \
    --scenario "$orientation" "${dual[@]}"
  bench foreign_b --tier foreign --scenario "$orientation" panda_dual --problems 50 "${all[@]}"
  bench ompl_b --tier hard foreign --scenario "$orientation" --planner ompl_rrtconnect \
    --problems 15 "${at_20s[@]}"
  bench ompl_c --tier standard hard foreign --scenario "${dual[@]}" \
    --planner ompl_rrtconnect --problems 3 "${at_20s[@]}"
}
case $only in
  a) group_a; exit 0 ;;
  b) group_b; exit 0 ;;
esac
in_parallel group_a group_b

# The node's planner at the issue's 60 s bar on the hard and foreign tiers, one tier per process.
lpo_60s_hard() {
  bench lpo_60s_hard --tier hard --scenario "$orientation" "${dual[@]}" \
    --planner lcbirrt_lpo_i5 --problems 50 --time-limit 60 --resume --no-progress
}
lpo_60s_foreign() {
  bench lpo_60s_foreign --tier foreign --scenario "$orientation" "${dual[@]}" \
    --planner lcbirrt_lpo_i5 --problems 50 --time-limit 60 --resume --no-progress
}
in_parallel lpo_60s_hard lpo_60s_foreign
runs_20s=()
for f in "$runs"/*/runs.csv; do
  case $f in */lpo_60s_*) ;; *) runs_20s+=("$f") ;; esac
done
"$lp" bench-report "${runs_20s[@]}" --out benchmarks
"$lp" bench-report "$runs"/lpo_60s_*/runs.csv --out benchmarks/at_60s
