#!/usr/bin/env bash
# The selective-search curve of docs/results/more-scans.md: test success against 12, 24, 36 and 48 training scans
# with selective-search proposals, every choice on the validation scans. Run it in the folder of
# examples/ablation-wrong-declarations.sh, whose 12-scan world, classifier and test task lists it reuses (or from an
# empty folder: it makes them):
#
#   cd curve && ../examples/scaling-selective-search.sh   # about 5 hours on 2 cores
#
# Every stage resumes where it stopped (a store, a world or a run cut off halfway too); a finished stage leaves
# done/NAME and is skipped on a rerun.
set -euo pipefail
CONFIGS=${CONFIGS:-$(cd "$(dirname "$0")/../configs" && pwd)}
W=worlds; T=tuning-ss; E=eval-ss
SIZES=(12 24 36 48)
mkdir -p done tasks

# shellcheck source=examples/stages.sh
source "$(dirname "$0")/stages.sh"

first_stages

# the worlds and stores: 48 from 12, then 24 and 36 from 48
stage ss-store-12 cache ss 12
stage world-48 make_world 48 12
stage ss-store-48 cache ss 48 12
for N in 24 36; do
  stage "world-$N" make_world "$N" 48
  stage "ss-store-$N" cache ss "$N" 48
done

for N in "${SIZES[@]}"; do
  train_tasks "$N"
done

# 4 seeds at 12 scans, 2 at the others; the size validation chooses (the best mean over seeds of the kept
# checkpoints' validation success, a tie to the smaller world: `avos choose` keeps the first listed) gets 2 more
ss_run() {  # ss_run N SEEDS: train_run of configs/pqn.yaml at 4M env steps on the N-scan store
  train_run "runs/ss-$1" "$2" "stores/ss-$1" "$CONFIGS/pqn.yaml" 4000000
}
stage ss-train-12 ss_run 12 4
for N in 48 24 36; do
  stage "ss-train-$N" ss_run "$N" 2
done
choose ss-choose-size done/ss-choose-size.txt "${SIZES[@]/#/runs/ss-}"
C=${C#runs/ss-}  # the chosen size
[ "$C" = 12 ] || stage "ss-extend-$C" ss_run "$C" 4

# the thresholds read nothing but the validation features, the same at every size: tuned once
tune_thresholds tune-ss stores/ss-12
# the chosen size first, with its report (the issue's verdict), then the others
evaluate_size ss "$C" "stores/ss-$C" "runs/ss-$C"
stage "report-ss-$C" avos report "$E/$C/test-search" "$E/$C/test-termination" --out "report-ss-$C" --no-episodes
for N in "${SIZES[@]}"; do
  [ "$N" = "$C" ] || evaluate_size ss "$N" "stores/ss-$N" "runs/ss-$N"
done
stage scaling-ss avos scaling $E --out scaling-ss
