#!/usr/bin/env bash
# The demo's round of docs/results/demo.md ("The demo's GT agent with twice the budget"): two GT seeds at 4M env
# steps on the demo's store, `avos choose` against the four 2M seeds of examples/demo-seeds.sh on the held-out
# validation scans, then the 4M run's margins and its test cells beside the baselines. In the folder of a finished
# `avos demo`, after examples/demo-seeds.sh:
#
#   cd avos-demo && ../examples/demo-gt-budget.sh   # about 30 minutes on 2 cores; its report in report-gt-4m/
#
# Every stage resumes where it stopped; a finished stage leaves done/NAME and is skipped on a rerun.
set -euo pipefail
CONFIGS=${CONFIGS:-$(cd "$(dirname "$0")/../configs" && pwd)}
mkdir -p done
# shellcheck source=examples/stages.sh
source "$(dirname "$0")/stages.sh"

common=(--seed 0 --repeats-random 10 --workers 2)
R=runs-gt-4m T=thresholds-gt-4m
stage train-gt-4m train_run "$R" 2 stores/gt "$CONFIGS/pqn-tuned.yaml" 4000000 --set train.seed=0
choose gt-4m-choose done/gt-4m-choose.txt runs-seeds/gt "$R"
stage margin-search-gt-4m avos tune-threshold --store stores/gt --tasks 600 --method "ours:$R" --protocol search \
  --baselines-config thresholds/bayesian-search-gt/baselines.yaml --out "$T/ours-search" "${common[@]}"
stage margin-termination-gt-4m avos tune-threshold --store stores/gt --tasks 600 --method "ours:$R" \
  --protocol termination --baselines-config thresholds/ours-termination-gt/baselines.yaml \
  --out "$T/ours-termination" "${common[@]}"
methods=(--method "ours:$R" --method "ours:$R/seed_*")
stage search-gt-4m avos eval --store stores/gt --tasks tasks/search.csv "${methods[@]}" --method random-threshold \
  --method bayesian --baselines-config "$T/ours-search/baselines.yaml" --out eval-gt-4m/search-gt "${common[@]}"
stage termination-gt-4m avos eval-subtasks --kind termination --store stores/gt --tasks tasks/approach.csv \
  "${methods[@]}" --method certainty-threshold --baselines-config "$T/ours-termination/baselines.yaml" \
  --out eval-gt-4m/termination-gt "${common[@]}"
stage report-gt-4m avos report eval-gt-4m --out report-gt-4m
