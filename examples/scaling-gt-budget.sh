#!/usr/bin/env bash
# The eighth protocol round of docs/results/more-scans.md ("GT at 48 training scans with twice the budget"): GT
# proposals, 48 training scans, configs/pqn-tuned.yaml at 4M env steps a seed (the GT curve's 2M doubled), 4 seeds,
# every choice on the validation scans, the test tasks of every earlier round. Run it in the folder of the other
# curve scripts, whose 12-scan world, classifier and test task lists it reuses (or from an empty folder: it makes
# them):
#
#   cd curve && ../examples/scaling-gt-budget.sh   # about 2 hours on 2 cores from an empty folder
#
# Every stage resumes where it stopped; a finished stage leaves done/NAME and is skipped on a rerun.
set -euo pipefail
CONFIGS=${CONFIGS:-$(cd "$(dirname "$0")/../configs" && pwd)}
W=worlds; T=tuning-gt-budget; E=eval-gt-budget; R=runs/gt-48-4m
mkdir -p done tasks

# shellcheck source=examples/stages.sh
source "$(dirname "$0")/stages.sh"

first_stages
stage world-48 make_world 48 12
stage gt-store-48 cache gt 48
train_tasks 48

stage gt-48-4m-train train_run $R 4 stores/gt-48 "$CONFIGS/pqn-tuned.yaml" 4000000
# the kept checkpoints' validation success, recorded before any test task is run: the page compares its mean
# over seeds with the GT sizes trained at 2M (the rule declared there)
choose gt-48-4m-choose done/gt-48-4m-choose.txt $R

# the thresholds read nothing but the validation features, the same at every size: tuned on this store
tune_thresholds tune-gt-budget stores/gt-48
evaluate_size gt-budget 48 stores/gt-48 $R
stage report-gt-48-4m avos report $E/48/test-search $E/48/test-termination --out report-gt-48-4m --no-episodes
stage scaling-gt-budget avos scaling $E --out scaling-gt-budget
