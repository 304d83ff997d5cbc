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

world_options() {  # world_options N: the make-world options of the N-scan world (the `paper` preset enlarged)
  case $1 in
    12) echo "" ;;
    24) echo "--train-arrangements 2" ;;
    36) echo "--train-arrangements 2 --extra-train-homes 2" ;;
    48) echo "--train-arrangements 2 --extra-train-homes 4" ;;
  esac
}

make_world() {  # make_world N [FROM]: the N-scan world; FROM's scans are hard-linked in first (only time is saved)
  mkdir -p "$W/paper-$1"
  [ -z "${2:-}" ] || cp -aln "$W/paper-$2"/Home_* "$W/paper-$1"/
  # shellcheck disable=SC2046
  avos make-world --preset paper --seed 0 $(world_options "$1") --out "$W/paper-$1" --workers 2
  # a larger world's scans that this one does not hold are unlinked again
  python - "$W/paper-$1" <<'EOF'
import json, shutil, sys
from pathlib import Path
world = Path(sys.argv[1])
held = {scan for group in json.loads((world / "splits.json").read_text()).values() for scan in group}
for folder in world.glob("Home_*"):
    if folder.name not in held:
        shutil.rmtree(folder)
EOF
}

cache() {  # cache N [FROM]: the N-scan selective-search store; FROM's scans are hard-linked in first
  mkdir -p "stores/ss-$1"
  if [ -n "${2:-}" ]; then
    for scan in "$W/paper-$1"/Home_*; do
      [ -d "stores/ss-$2/${scan##*/}" ] && cp -aln "stores/ss-$2/${scan##*/}" "stores/ss-$1/"
    done
  fi
  avos cache-features --world "$W/paper-$1" --proposals selective-search --classifier classifier.pt \
    --out "stores/ss-$1" --workers 2
}

# the 12-scan world, the classifier and the test task lists, fixed before any run (the test scans are every size's)
stage world make_world 12
stage classifier avos train-classifier --products $W/paper-12/products --world $W/paper-12 --out classifier.pt
stage tasks-search avos make-tasks --world $W/paper-12 --kind search --per-pair 60 --seed 1 --out tasks/search.csv
stage tasks-approach avos make-tasks --world $W/paper-12 --kind approach --seed 1 --out tasks/approach.csv

# the worlds and stores: 48 from 12, then 24 and 36 from 48
stage ss-store-12 cache 12
stage world-48 make_world 48 12
stage ss-store-48 cache 48 12
for N in 24 36; do
  stage "world-$N" make_world "$N" 48
  stage "ss-store-$N" cache "$N" 48
done

# about 1,250 tasks on the training scans at every size, for the training-scan success
for N in "${SIZES[@]}"; do
  PP=$(((96 + N - 1) / N))
  stage "tasks-train-search-$N" avos make-tasks --world "$W/paper-$N" --split train --per-pair $PP --seed 1 \
    --out "tasks/train-search-$N.csv"
  stage "tasks-train-approach-$N" avos make-tasks --world "$W/paper-$N" --split train --kind approach \
    --per-pair $PP --seed 1 --out "tasks/train-approach-$N.csv"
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
stage tune-ss-rt avos tune-threshold --store stores/ss-12 --method random-threshold --out $T/rt --workers 2
stage tune-ss-ct avos tune-threshold --store stores/ss-12 --method certainty-threshold --out $T/ct --workers 2
evaluate_size() {  # evaluate_size N: the N-scan size's margins and planner's mass tuned, then its evaluations
  local N=$1 S=stores/ss-$1 R=runs/ss-$1
  # the agent's margins, then the planner's mass, on the validation tasks, chained per protocol on the thresholds
  stage "tune-ss-$N-ours-search" avos tune-threshold --store "$S" --method "ours:$R" --protocol search \
    --baselines-config $T/rt/baselines.yaml --out "$T/$N/ours-search" --workers 2
  stage "tune-ss-$N-ours-termination" avos tune-threshold --store "$S" --method "ours:$R" --protocol termination \
    --baselines-config $T/ct/baselines.yaml --out "$T/$N/ours-termination" --workers 2
  stage "tune-ss-$N-bayesian-search" avos tune-threshold --store "$S" --method bayesian --protocol search \
    --tasks 250 --baselines-config "$T/$N/ours-search/baselines.yaml" --out "$T/$N/bayesian-search" --workers 2
  stage "tune-ss-$N-bayesian-termination" avos tune-threshold --store "$S" --method bayesian --protocol termination \
    --tasks 250 --baselines-config "$T/$N/ours-termination/baselines.yaml" --out "$T/$N/bayesian-termination" \
    --workers 2
  # the test tasks against the baselines, then the agent's seeds on the validation and training-scan tasks
  local methods=(--method "ours:$R" --method "ours:$R/seed_*")
  stage "eval-ss-$N-test-search" avos eval --store "$S" --tasks tasks/search.csv "${methods[@]}" \
    --method bayesian --method random-threshold --baselines-config "$T/$N/bayesian-search/baselines.yaml" \
    --workers 2 --out "$E/$N/test-search"
  stage "eval-ss-$N-test-termination" avos eval-subtasks --kind termination --store "$S" --tasks tasks/approach.csv \
    "${methods[@]}" --method bayesian --method certainty-threshold \
    --baselines-config "$T/$N/bayesian-termination/baselines.yaml" --workers 2 --out "$E/$N/test-termination"
  cat $T/rt/tasks.csv "tasks/train-search-$N.csv" > "tasks/own-search-ss-$N.csv"
  cat $T/ct/tasks.csv "tasks/train-approach-$N.csv" > "tasks/own-approach-ss-$N.csv"
  stage "eval-ss-$N-own-search" avos eval --store "$S" --tasks "tasks/own-search-ss-$N.csv" "${methods[@]}" \
    --baselines-config "$T/$N/ours-search/baselines.yaml" --workers 2 --out "$E/$N/own-search"
  stage "eval-ss-$N-own-termination" avos eval-subtasks --kind termination --store "$S" \
    --tasks "tasks/own-approach-ss-$N.csv" "${methods[@]}" --baselines-config "$T/$N/ours-termination/baselines.yaml" \
    --workers 2 --out "$E/$N/own-termination"
}
# the chosen size first, with its report (the issue's verdict), then the others
evaluate_size "$C"
stage "report-ss-$C" avos report "$E/$C/test-search" "$E/$C/test-termination" --out "report-ss-$C" --no-episodes
for N in "${SIZES[@]}"; do
  [ "$N" = "$C" ] || evaluate_size "$N"
done
stage scaling-ss avos scaling $E --out scaling-ss
