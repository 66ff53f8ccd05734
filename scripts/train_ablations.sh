#!/usr/bin/env bash
# Retrain the imagination ablations with the shipped GOAL model's recipe, steps and data
# (issue 15, item 8): the shipped file went through three stages, each started from the
# previous stage's exported EMA weights, and an ablation goes through the same three with
# one setting changed:
#   A  recipe v2 on 2,400 version-2 houses   config/models/imagination_goal_v2.yaml     stop at step 1,100
#   B  recipe v2 on 2,400 version-3 houses   config/models/imagination_goal_v3.yaml     stop at step   900
#   C  the long continuation, v3 houses      config/models/imagination_goal_v3long.yaml all 4,500 steps
# (17,600 + 14,400 + 72,000 = 104,000 samples). The shipped file's stages A and B were the
# checkpoints with the best VAL hit@2m; an ablation stops at the same step numbers, so steps
# are identical and no selection is made for it.
#
#   ABLATION=no_llm      bash scripts/train_ablations.sh    # prior_lambda 0
#   ABLATION=independent bash scripts/train_ablations.sh    # Gaussian source + cross-attention
#
# Every stage resumes from its run directory after an interruption; a finished stage (its
# exported file exists) is skipped. Output: runs/ablation_<name>/{a,b,c}.pt. The shipped file
# is exported from stage C's run with the card's settings chosen on VAL, e.g.
#   goal train imagination --config config/models/imagination_goal_v3long.yaml \
#       --set coupling.kind=independent --set train.data=houses:data/imagination/houses_v3_train2400 \
#       --set train.val_data=data/imagination/val40_v3 --set train.init_from=runs/ablation_independent/b.pt \
#       --out runs/ablation_independent/c --export-only \
#       --export models/imagination_independent.pt --name imagination_independent \
#       --n-steps N --samples-per-call 8 --waypoint-threshold T
# (the independent coupling is scored as the mean of 8 draws). One thread (train.num_threads).
set -euo pipefail
cd "$(dirname "$0")/.."
GOAL=${GOAL:-.venv/bin/goal}
NAME=${ABLATION:?set ABLATION=no_llm or ABLATION=independent}
case "$NAME" in
  no_llm)      SET=(--set coupling.prior_lambda=0.0) ; FILE=imagination_goal_no_llm ;;
  independent) SET=(--set coupling.kind=independent) ; FILE=imagination_independent ;;
  *) echo "unknown ABLATION=$NAME (no_llm | independent)" >&2; exit 2 ;;
esac
RUN=${RUN:-runs/ablation_$NAME}
V2_HOUSES=${V2_HOUSES:-data/imagination/houses_v2_train2400}
V3_HOUSES=${V3_HOUSES:-data/imagination/houses_v3_train2400}
VAL=${VAL:-data/imagination/val40_v3}
mkdir -p "$RUN"

[ -f "$V2_HOUSES/manifest.json" ] || "$GOAL" train houses --out "$V2_HOUSES" --houses 2400 \
    --config config/datasets/houses_v2.yaml --no-progress
[ -f "$V3_HOUSES/manifest.json" ] || "$GOAL" train houses --out "$V3_HOUSES" --houses 2400 --no-progress
[ -f "$VAL/manifest.json" ] || "$GOAL" dataset build --out "$VAL" --split val --houses 40 \
    --samples-per-house 2 --mask-kinds square egocentric --workers 1

stage() {  # stage LETTER CONFIG HOUSES STOP_STEP INIT
  local s=$1 config=$2 houses=$3 stop=$4 init=$5
  [ -f "$RUN/$s.pt" ] && { echo "stage $s: $RUN/$s.pt exists, skipped"; return; }
  local args=(--config "$config" "${SET[@]}" --set "train.data=houses:$houses"
              --set "train.val_data=$VAL" --out "$RUN/$s" --no-progress)
  [ -n "$init" ] && args+=(--set "train.init_from=$init")
  [ -n "$stop" ] && args+=(--steps "$stop")
  echo "stage $s: $config ${stop:+(stop at step $stop)} ${init:+from $init}"
  "$GOAL" train imagination "${args[@]}"
  "$GOAL" train imagination "${args[@]}" --export-only --export "$RUN/$s.pt.tmp" --name "$FILE"
  mv "$RUN/$s.pt.tmp" "$RUN/$s.pt"
}
stage a config/models/imagination_goal_v2.yaml     "$V2_HOUSES" "${STOP_A:-1100}" ""
stage b config/models/imagination_goal_v3.yaml     "$V3_HOUSES" "${STOP_B:-900}"  "$RUN/a.pt"
stage c config/models/imagination_goal_v3long.yaml "$V3_HOUSES" "${STOP_C:-}"     "$RUN/b.pt"
echo "done: $RUN/c.pt"
