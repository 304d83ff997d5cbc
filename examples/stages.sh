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
