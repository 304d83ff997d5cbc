# Sourced by the examples' long scripts. stage NAME COMMAND... runs COMMAND once, logging its minutes; a
# finished stage leaves done/NAME (its minutes) and is skipped on a rerun.
stage() {
  local name=$1
  shift
  [ -e "done/$name" ] && return 0
  local start=$SECONDS
  echo "== $name: $(date -u +%H:%M:%S)"
  "$@" || return  # a failed stage leaves no done/NAME
  echo "== $name: $(((SECONDS - start) / 60)).$(((SECONDS - start) % 60 * 10 / 60)) minutes" | tee "done/$name"
}

# train_run RUN SEEDS STORE CONFIG STEPS SETTINGS...: a new run of CONFIG on STORE at STEPS env steps a seed, or RUN
# resumed (a run cut off in training too) up to SEEDS seeds
train_run() {
  local run=$1 seeds=$2 store=$3 config=$4 steps=$5
  shift 5
  if [ -e "$run/run.json" ]; then
    avos train --resume "$run" --seeds "$seeds" --workers 2
  else
    avos train --config "$config" --store "$store" --out "$run" --seeds "$seeds" --workers 2 \
      --set train.total_steps="$steps" --set train.time_limit_minutes=null "$@"
  fi
}

# choose NAME FILE RUN...: `avos choose` over the runs, once (stage NAME), its output saved in FILE; C is the run
# it names
choose() {
  local name=$1 file=$2
  shift 2
  stage "$name" bash -c "COLUMNS=200 avos choose $* 2>&1 | tee $file"
  C=$(sed -n 's/^Chosen: \([^ ]*\) .*/\1/p' "$file")
  [ -n "$C" ] || { echo "$file: no 'Chosen:' line; delete done/$name and rerun" >&2; exit 1; }
}

PRESET=${PRESET:-paper}  # the world preset the curve enlarges; its N-scan world is $W/$PRESET-N

world_options() {  # world_options N: the make-world options of the $PRESET world enlarged to N training scans
  case $PRESET-$1 in
    paper-12 | small-3) echo "" ;;
    paper-24) echo "--train-arrangements 2" ;;
    paper-36) echo "--train-arrangements 2 --extra-train-homes 2" ;;
    paper-48) echo "--train-arrangements 2 --extra-train-homes 4" ;;
    small-6) echo "--extra-train-homes 1" ;;
    small-9) echo "--extra-train-homes 2" ;;
    *) echo "world_options: no $PRESET world of $1 training scans" >&2 && return 1 ;;
  esac
}

make_world() {  # make_world N [FROM]: the N-scan world in $W; FROM's scans are hard-linked in first (saves time only)
  local options
  options=$(world_options "$1")
  mkdir -p "$W/$PRESET-$1"
  [ -z "${2:-}" ] || cp -aln "$W/$PRESET-$2"/Home_* "$W/$PRESET-$1"/
  # shellcheck disable=SC2086
  avos make-world --preset "$PRESET" --seed 0 $options --out "$W/$PRESET-$1" --workers 2
  # a larger world's scans that this one does not hold are unlinked again
  python - "$W/$PRESET-$1" <<'PY'
import json, shutil, sys
from pathlib import Path
world = Path(sys.argv[1])
held = {scan for group in json.loads((world / "splits.json").read_text()).values() for scan in group}
for folder in world.glob("Home_*"):
    if folder.name not in held:
        shutil.rmtree(folder)
PY
}

# cache KIND N [FROM]: the N-scan world's store stores/KIND-N, KIND gt or ss (selective search); FROM's store's
# scans are hard-linked in first
cache() {
  local kind=$1 n=$2 from=${3:-} proposals=gt
  [ "$kind" = gt ] || proposals=selective-search
  mkdir -p "stores/$kind-$n"
  if [ -n "$from" ]; then
    for scan in "$W/$PRESET-$n"/Home_*; do
      [ -d "stores/$kind-$from/${scan##*/}" ] && cp -aln "stores/$kind-$from/${scan##*/}" "stores/$kind-$n/"
    done
  fi
  avos cache-features --world "$W/$PRESET-$n" --proposals $proposals --classifier classifier.pt \
    --out "stores/$kind-$n" --workers 2
}

# evaluate_size TAG N STORE RUN: RUN's margins and the planner's mass tuned on STORE's validation tasks (chained per
# protocol on the thresholds' tunings $T/rt and $T/ct), then the evaluations into $E/N: the test tasks against the
# baselines, the agent's seeds on the validation and training-scan tasks. TAG names the stages (TAG-N-...).
evaluate_size() {
  local tag=$1 N=$2 S=$3 R=$4
  stage "tune-$tag-$N-ours-search" avos tune-threshold --store "$S" --method "ours:$R" --protocol search \
    --baselines-config "$T/rt/baselines.yaml" --out "$T/$N/ours-search" --workers 2
  stage "tune-$tag-$N-ours-termination" avos tune-threshold --store "$S" --method "ours:$R" --protocol termination \
    --baselines-config "$T/ct/baselines.yaml" --out "$T/$N/ours-termination" --workers 2
  stage "tune-$tag-$N-bayesian-search" avos tune-threshold --store "$S" --method bayesian --protocol search \
    --tasks 250 --baselines-config "$T/$N/ours-search/baselines.yaml" --out "$T/$N/bayesian-search" --workers 2
  stage "tune-$tag-$N-bayesian-termination" avos tune-threshold --store "$S" --method bayesian \
    --protocol termination --tasks 250 --baselines-config "$T/$N/ours-termination/baselines.yaml" \
    --out "$T/$N/bayesian-termination" --workers 2
  local methods=(--method "ours:$R" --method "ours:$R/seed_*")
  stage "eval-$tag-$N-test-search" avos eval --store "$S" --tasks tasks/search.csv "${methods[@]}" \
    --method bayesian --method random-threshold --baselines-config "$T/$N/bayesian-search/baselines.yaml" \
    --workers 2 --out "$E/$N/test-search"
  stage "eval-$tag-$N-test-termination" avos eval-subtasks --kind termination --store "$S" \
    --tasks tasks/approach.csv "${methods[@]}" --method bayesian --method certainty-threshold \
    --baselines-config "$T/$N/bayesian-termination/baselines.yaml" --workers 2 --out "$E/$N/test-termination"
  cat "$T/rt/tasks.csv" "tasks/train-search-$N.csv" > "tasks/own-search-$tag-$N.csv"
  cat "$T/ct/tasks.csv" "tasks/train-approach-$N.csv" > "tasks/own-approach-$tag-$N.csv"
  stage "eval-$tag-$N-own-search" avos eval --store "$S" --tasks "tasks/own-search-$tag-$N.csv" "${methods[@]}" \
    --baselines-config "$T/$N/ours-search/baselines.yaml" --workers 2 --out "$E/$N/own-search"
  stage "eval-$tag-$N-own-termination" avos eval-subtasks --kind termination --store "$S" \
    --tasks "tasks/own-approach-$tag-$N.csv" "${methods[@]}" \
    --baselines-config "$T/$N/ours-termination/baselines.yaml" --workers 2 --out "$E/$N/own-termination"
}

# tune_thresholds PREFIX STORE: random + threshold's and the certainty threshold's thresholds on STORE's validation
# tasks, into $T/rt and $T/ct (stages PREFIX-rt, PREFIX-ct)
tune_thresholds() {
  stage "$1-rt" avos tune-threshold --store "$2" --method random-threshold --out "$T/rt" --workers 2
  stage "$1-ct" avos tune-threshold --store "$2" --method certainty-threshold --out "$T/ct" --workers 2
}

# train_tasks N: about 1,250 search and as many termination tasks on the N-scan world's training scans, for the
# training-scan success
train_tasks() {
  local pp=$(((96 + $1 - 1) / $1))
  stage "tasks-train-search-$1" avos make-tasks --world "$W/$PRESET-$1" --split train --per-pair $pp --seed 1 \
    --out "tasks/train-search-$1.csv"
  stage "tasks-train-approach-$1" avos make-tasks --world "$W/$PRESET-$1" --split train --kind approach \
    --per-pair $pp --seed 1 --out "tasks/train-approach-$1.csv"
}

# first_stages: the 12-scan world, the classifier and the test task lists, fixed before any run (the test scans are
# every size's)
first_stages() {
  stage world make_world 12
  stage classifier avos train-classifier --products "$W/paper-12/products" --world "$W/paper-12" --out classifier.pt
  stage tasks-search avos make-tasks --world "$W/paper-12" --kind search --per-pair 60 --seed 1 \
    --out tasks/search.csv
  stage tasks-approach avos make-tasks --world "$W/paper-12" --kind approach --seed 1 --out tasks/approach.csv
}
