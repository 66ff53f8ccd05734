#!/usr/bin/env bash
# Start or resume the issue-11 ObjectNav test run of agent revision 7 (protocol:
# docs/benchmark.md) from the per-episode records committed in benchmarks/results/objectnav_v6/
# (random and frontier: session 8), on the same 300 episodes as the revision-6 run (benchmarks/results/objectnav_v5/,
# whose records this code no longer reproduces: AGENT_REVISION differs, so they are kept as
# that table's evidence and never mixed in).
# Finished episodes are never re-run; the imagination policies use the weights shipped at
# commit PIN (SHA-256 prefixes in the tables), so a newer shipped model never mixes into this run.
# Background processes, one thread each, nice 19: the four policies of the headline and of
# the sanity check run as two processes (random + frontier, ~12 CPU-s per episode; goal +
# oracle, ~17 CPU-s per episode); ABLATIONS=1 adds the three ablations (~95 CPU-s per
# episode) as a third, EXT=1 the goal_frontier extension (session 8) as its own process,
# GT=1 the four headline policies in gt mode (rendered RGB-D, the
# first 150 episodes of the same set) as two more (session 11: rerun with the pocket rule,
# goal_core.eval.config.exploration_for; the records made without it are in git at c625474), LEARNED=1 frontier and goal in learned mode
# (the shipped UNet and LEARNED_DETECTION on rendered RGB-D, the same 150 episodes; issue 14's
# column; a retrained UNet or a re-tuned rule reruns these records; session 11: restarted
# with the pocket rule; session 16: restarted for the UNet retrained on 800 houses and its rule,
# the session-13 records kept apart in test_learned_seg13/; session 17: restarted for the UNet
# trained 5,000 more steps, the session-16 records kept apart in test_learned_seg16/; session 18:
# restarted for the incremental passes' context fusion and the 0.8 rule, the session-17 records
# kept apart in test_learned_seg17/) as one
# process per policy.
# Each process writes the tables of its own policies to $RUN/tables; the committed tables
# come from one --report-only command over all of them (docs/benchmark.md).
set -euo pipefail
cd "$(dirname "$0")/.."
RUN=runs/objectnav_v6
REC=benchmarks/results/objectnav_v6
SET=benchmarks/results/objectnav_v5/test_episodes_300_48m.json   # the same episodes
PIN=a0a0aba   # imagination_goal.pt of session 7 (104k samples)
PIN_NO_LLM=6bb3a8d   # session 12: imagination_goal_no_llm.pt retrained with the shipped recipe (three stages)
PIN_INDEP=fb8e9cb   # session 18: imagination_independent.pt retrained with the same recipe (fb71dac's file before)
mkdir -p "$RUN"
[ -e "$RUN/test_episodes_300_48m.json" ] || cp "$SET" "$RUN/"
if [ -d "$REC" ]; then
  (cd "$REC" && find . -name '*.json') | while read -r f; do
    [ -e "$RUN/$f" ] || { mkdir -p "$(dirname "$RUN/$f")"; cp "$REC/$f" "$RUN/$f"; }
  done
fi
for mode in test_gt2d test_gt test_learned; do
  mkdir -p "$RUN/$mode/weights"
  for w in imagination_goal imagination_goal_no_llm imagination_independent; do
    pin=$PIN; [ "$w" = imagination_goal_no_llm ] && pin=$PIN_NO_LLM
    [ "$w" = imagination_independent ] && pin=$PIN_INDEP
    git show "$pin:models/$w.pt" > "$RUN/$mode/weights/$w.pt.tmp"   # the pinned file, always
    if cmp -s "$RUN/$mode/weights/$w.pt.tmp" "$RUN/$mode/weights/$w.pt"; then
      rm "$RUN/$mode/weights/$w.pt.tmp"
    else
      mv "$RUN/$mode/weights/$w.pt.tmp" "$RUN/$mode/weights/$w.pt"
    fi
  done
done
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
B=".venv/bin/python benchmarks/objectnav.py --split test --out $RUN --results $RUN/tables --figures 0 --workers 1 --episodes 300 --chunk 2"
start() {  # start LOG ARGS... unless the same arguments already run
  local log=$1; shift
  pgrep -f -- "$*\$" > /dev/null || nice -n 19 $B "$@" >> "$RUN/$log" 2>&1 < /dev/null &
}
start gt2d_a.log --mode gt2d --policies random,frontier
start gt2d_g.log --mode gt2d --policies goal,oracle
[ "${ABLATIONS:-0}" = 1 ] && start gt2d_b.log --mode gt2d --policies prior_only,goal_no_llm,independent_coupling
[ "${PRIOR:-0}" = 1 ] && start gt2d_p.log --mode gt2d --policies prior_only   # session 11: the weight-free ablation alone
[ "${NO_LLM:-0}" = 1 ] && start gt2d_n.log --mode gt2d --policies goal_no_llm  # session 13: the retrained w/o-LLM file alone
[ "${EXT:-0}" = 1 ] && start gt2d_x.log --mode gt2d --policies goal_frontier
[ "${GT:-0}" = 1 ] && start gt_a.log --limit 150 --mode gt --policies random,frontier
[ "${GT:-0}" = 1 ] && start gt_g.log --limit 150 --mode gt --policies goal,oracle
[ "${LEARNED:-0}" = 1 ] && start learned_f.log --limit 150 --mode learned --policies frontier
[ "${LEARNED:-0}" = 1 ] && start learned_g.log --limit 150 --mode learned --policies goal
echo "started; logs in $RUN/*.log"
