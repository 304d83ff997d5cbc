#!/usr/bin/env bash
# The sixth protocol round of docs/results/more-scans.md ("Aiming at the wrong declarations"), from an empty
# folder: the 12-scan `paper` world, its GT store, the base run (configs/pqn-tuned.yaml, 4 seeds, 2M env steps) and
# four options (2 seeds each), the choice by validation, then the test evaluations for the ablation table.
#
#   mkdir -p curve && cd curve && ../examples/ablation-wrong-declarations.sh   # about 2.5 hours on 2 cores
#
# Every avos command resumes where it stopped; a finished stage leaves done/NAME and is skipped on a rerun.
set -euo pipefail
CONFIGS=${CONFIGS:-$(cd "$(dirname "$0")/../configs" && pwd)}
W=worlds/paper-12; S=stores/gt-12; T=tuning; E=eval/12; A=ablation
BUDGET=(--set train.total_steps=2000000 --set train.time_limit_minutes=null)
mkdir -p done tasks $A

stage() {  # stage NAME COMMAND...: run once, log its minutes
  local name=$1
  shift
  [ -e "done/$name" ] && return 0
  local start=$SECONDS
  echo "== $name: $(date -u +%H:%M:%S)"
  "$@"
  echo "== $name: $(((SECONDS - start) / 60)).$(((SECONDS - start) % 60 * 10 / 60)) minutes" | tee "done/$name"
}

stage world avos make-world --preset paper --seed 0 --out $W --workers 2
stage classifier avos train-classifier --products $W/products --world $W --out classifier.pt
stage tasks-search avos make-tasks --world $W --kind search --per-pair 60 --seed 1 --out tasks/search.csv
stage tasks-approach avos make-tasks --world $W --kind approach --seed 1 --out tasks/approach.csv
stage store avos cache-features --world $W --proposals gt --classifier classifier.pt --out $S --workers 2

# the four options, each one setting of configs/pqn-tuned.yaml changed; then the base run
OPTIONS=(view-dropout noise-all objects-noise wrong-penalty)
declare -A SETTING=(
  [view-dropout]="--set net.input_dropout.view=0.5"
  [noise-all]="--set net.input_noise.view=0.05 --set net.input_noise.crop=0.05"
  [objects-noise]="--set net.input_noise.objects=0.3"
  [wrong-penalty]="--set env.rewards.declare_wrong=-100"
)
for name in "${OPTIONS[@]}"; do
  # shellcheck disable=SC2086  # the settings are several words on purpose
  stage "abl-$name" avos train --config "$CONFIGS/pqn-tuned.yaml" --store $S --out runs/abl-$name --seeds 2 \
    --workers 2 "${BUDGET[@]}" ${SETTING[$name]}
done
stage base avos train --config "$CONFIGS/pqn-tuned.yaml" --store $S --out runs/gt-12 --seeds 4 --workers 2 \
  "${BUDGET[@]}"

# the choice, on the validation scans only; recorded before any option meets a test task
stage choose bash -c "avos choose runs/gt-12 ${OPTIONS[*]/#/runs/abl-} | tee $A/choose.txt"

# the base run's margins on the validation tasks (the options are tested at these)
stage tune-rt avos tune-threshold --store $S --method random-threshold --out $T/rt --workers 2
stage tune-ct avos tune-threshold --store $S --method certainty-threshold --out $T/ct --workers 2
stage tune-ours-search avos tune-threshold --store $S --method ours:runs/gt-12 --protocol search \
  --baselines-config $T/rt/baselines.yaml --out $T/12/ours-search --workers 2
stage tune-ours-termination avos tune-threshold --store $S --method ours:runs/gt-12 --protocol termination \
  --baselines-config $T/ct/baselines.yaml --out $T/12/ours-termination --workers 2

# the test tasks: the base run (kept seed and every seed) and every option's seeds
SEEDS=(--method ours:runs/gt-12 --method "ours:runs/gt-12/seed_*")
for name in "${OPTIONS[@]}"; do SEEDS+=(--method "ours:runs/abl-$name/seed_*"); done
stage test-search avos eval --store $S --tasks tasks/search.csv "${SEEDS[@]}" \
  --baselines-config $T/12/ours-search/baselines.yaml --workers 2 --out $A/test-search
stage test-termination avos eval-subtasks --kind termination --store $S --tasks tasks/approach.csv "${SEEDS[@]}" \
  --baselines-config $T/12/ours-termination/baselines.yaml --workers 2 --out $A/test-termination
stage report avos report $A/test-search $A/test-termination --out $A/report --no-episodes
