#!/usr/bin/env bash
# Resume the issue-11 ObjectNav test run (protocol: docs/benchmark.md) from the per-episode
# records committed in benchmarks/results/objectnav_v2/. Finished episodes are never re-run;
# the imagination policies keep the weights the run started with (commit PIN, SHA-256
# prefixes in the tables), so a newer shipped model never mixes into this run.
# Six background processes, one thread each, nice 19 (frontier apart: it was rerun from
# the start after its utility was tuned on val, benchmarks/results/frontier_val_sweep.md).
# Tables at any time: add --report-only.
set -euo pipefail
cd "$(dirname "$0")/.."
RUN=runs/objectnav_v2
REC=benchmarks/results/objectnav_v2
PIN=7c592a4
mkdir -p "$RUN"
(cd "$REC" && find . -name '*.json') | while read -r f; do
  [ -e "$RUN/$f" ] || { mkdir -p "$(dirname "$RUN/$f")"; cp "$REC/$f" "$RUN/$f"; }
done
for mode in test_gt2d test_gt; do
  mkdir -p "$RUN/$mode/weights"
  for w in imagination_goal imagination_goal_no_llm imagination_independent; do
    [ -e "$RUN/$mode/weights/$w.pt" ] || git show "$PIN:models/$w.pt" > "$RUN/$mode/weights/$w.pt"
  done
done
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
B=".venv/bin/python benchmarks/objectnav.py --split test --out $RUN --figures 0 --workers 1 --episodes 300"
start() {  # start LOG ARGS... unless the same arguments already run
  local log=$1; shift
  pgrep -f -- "$*\$" > /dev/null || nice -n 19 $B "$@" >> "$RUN/$log" 2>&1 < /dev/null &
}
start gt2d_a.log --mode gt2d --policies random,prior_only,goal_no_llm
start gt2d_b.log --mode gt2d --policies goal,oracle
start gt2d_c.log --mode gt2d --policies independent_coupling
start gt2d_f.log --mode gt2d --policies frontier
start gt.log --limit 150 --mode gt --policies random,goal,oracle
start gt_f.log --limit 150 --mode gt --policies frontier
echo "started; logs in $RUN/*.log"
