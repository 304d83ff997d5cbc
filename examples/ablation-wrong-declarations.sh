#!/usr/bin/env bash
# The sixth protocol round of docs/results/more-scans.md ("Aiming at the wrong declarations"), from an empty
# folder: the 12-scan `paper` world, its GT store, the base run (configs/pqn-tuned.yaml, 4 seeds, 2M env steps) and
# four options (2 seeds each), the choice by validation, then the test evaluations for the ablation table.
#
#   mkdir -p curve && cd curve && ../examples/ablation-wrong-declarations.sh   # about 2.5 hours on 2 cores
#
# Every stage resumes where it stopped (a run cut off in training too); a finished stage leaves done/NAME and
# is skipped on a rerun.
set -euo pipefail
CONFIGS=${CONFIGS:-$(cd "$(dirname "$0")/../configs" && pwd)}
W=worlds; S=stores/gt-12; T=tuning; A=ablation
mkdir -p done tasks $A

# shellcheck source=examples/stages.sh
source "$(dirname "$0")/stages.sh"

TUNED=("$S" "$CONFIGS/pqn-tuned.yaml" 2000000)  # train_run's store, config and steps for every run here

first_stages
stage store cache gt 12

# the four options, each one setting of configs/pqn-tuned.yaml changed; then the base run
stage abl-view-dropout train_run runs/abl-view-dropout 2 "${TUNED[@]}" --set net.input_dropout.view=0.5
stage abl-noise-all train_run runs/abl-noise-all 2 "${TUNED[@]}" --set net.input_noise.view=0.05 \
  --set net.input_noise.crop=0.05
stage abl-objects-noise train_run runs/abl-objects-noise 2 "${TUNED[@]}" --set net.input_noise.objects=0.3
stage abl-wrong-penalty train_run runs/abl-wrong-penalty 2 "${TUNED[@]}" --set env.rewards.declare_wrong=-100
stage base train_run runs/gt-12 4 "${TUNED[@]}"
RUNS=(runs/gt-12 runs/abl-view-dropout runs/abl-noise-all runs/abl-objects-noise runs/abl-wrong-penalty)

# the choice, on the validation scans only, recorded before any option meets a test task; an option that ranks
# first gets seeds 2 and 3 and the choice is made again with 4 seeds each
choose choose $A/choose.txt "${RUNS[@]}"
if [ "$C" != runs/gt-12 ]; then
  stage extend train_run "$C" 4 "${TUNED[@]}"
  choose choose-4 $A/choose-4.txt "${RUNS[@]}"
fi

# every declaration rule on the validation tasks: where an option is chosen, its own margins and the planner's
# mass, chained as in the fifth round, and its test against the baselines; then the base run's margins, at which
# every option's seeds meet the test tasks for the ablation table
tune_thresholds tune $S
tune_run() {  # tune_run RUN NAME: the agent's search and termination margins, into $T/NAME
  stage "tune-$2-search" avos tune-threshold --store $S --method "ours:$1" --protocol search \
    --baselines-config $T/rt/baselines.yaml --out "$T/$2/ours-search" --workers 2
  stage "tune-$2-termination" avos tune-threshold --store $S --method "ours:$1" --protocol termination \
    --baselines-config $T/ct/baselines.yaml --out "$T/$2/ours-termination" --workers 2
}
if [ "$C" != runs/gt-12 ]; then
  tune_run "$C" chosen
  stage tune-chosen-mass-search avos tune-threshold --store $S --method bayesian --protocol search --tasks 250 \
    --baselines-config $T/chosen/ours-search/baselines.yaml --out $T/chosen/bayesian-search --workers 2
  stage tune-chosen-mass-termination avos tune-threshold --store $S --method bayesian --protocol termination \
    --tasks 250 --baselines-config $T/chosen/ours-termination/baselines.yaml --out $T/chosen/bayesian-termination \
    --workers 2
  stage chosen-search avos eval --store $S --tasks tasks/search.csv --method "ours:$C" --method "ours:$C/seed_*" \
    --method bayesian --method random-threshold --baselines-config $T/chosen/bayesian-search/baselines.yaml \
    --workers 2 --out $A/chosen-search
  stage chosen-termination avos eval-subtasks --kind termination --store $S --tasks tasks/approach.csv \
    --method "ours:$C" --method "ours:$C/seed_*" --method bayesian --method certainty-threshold \
    --baselines-config $T/chosen/bayesian-termination/baselines.yaml --workers 2 --out $A/chosen-termination
  stage chosen-report avos report $A/chosen-search $A/chosen-termination --out $A/chosen-report --no-episodes
fi

tune_run runs/gt-12 base

# the test tasks: every run's kept seed and seeds at the base run's margins, each run in its own folders
for run in "${RUNS[@]}"; do
  name=${run#runs/}
  METHODS=(--method "ours:$run" --method "ours:$run/seed_*")
  stage "test-$name-search" avos eval --store $S --tasks tasks/search.csv "${METHODS[@]}" \
    --baselines-config $T/base/ours-search/baselines.yaml --workers 2 --out $A/test/$name-search
  stage "test-$name-termination" avos eval-subtasks --kind termination --store $S --tasks tasks/approach.csv \
    "${METHODS[@]}" --baselines-config $T/base/ours-termination/baselines.yaml --workers 2 \
    --out $A/test/$name-termination
done
stage report avos report $A/test --out $A/report --no-episodes
