#!/usr/bin/env bash
# The demo's round of docs/results/demo.md ("The demo's agents over four seeds"): seeds 1-3 of each of the demo's
# two agents trained beside its seed 0 (the demo's run, copied and resumed with more seeds), the kept seed by
# validation as `avos train` keeps it, its margins tuned on the demo's 600 validation tasks, then every seed and the
# baselines on the demo's test tasks. In the folder of a finished `avos demo`:
#
#   cd avos-demo && ../examples/demo-seeds.sh   # about 45 minutes on 2 cores; its report in report-seeds/
#
# Every stage resumes where it stopped; a finished stage leaves done/NAME and is skipped on a rerun.
set -euo pipefail
mkdir -p done runs-seeds
# shellcheck source=examples/stages.sh
source "$(dirname "$0")/stages.sh"

common=(--seed 0 --repeats-random 10 --workers 2)
for p in gt ss; do
  [ -d "runs-seeds/$p" ] || cp -a "runs/$p" "runs-seeds/$p"
done
# GT's three new seeds two at a time, selective search's (half as long) one at a time beside them
stage train-gt avos train --resume runs-seeds/gt --seeds 4 --workers 2 &
gt=$!
stage train-ss avos train --resume runs-seeds/ss --seeds 4 --workers 1 &
ss=$!
wait $gt && wait $ss
for p in ss gt; do
  store=stores/$([ "$p" = ss ] && echo selective-search || echo gt)
  R=runs-seeds/$p T=thresholds-seeds
  # the kept seed's margins, chained on the demo's tunings of the baselines (which do not depend on the agent)
  stage "margin-search-$p" avos tune-threshold --store "$store" --tasks 600 --method "ours:$R" --protocol search \
    --baselines-config "thresholds/bayesian-search-$p/baselines.yaml" --out "$T/ours-search-$p" "${common[@]}"
  stage "margin-termination-$p" avos tune-threshold --store "$store" --tasks 600 --method "ours:$R" \
    --protocol termination --baselines-config "thresholds/ours-termination-$p/baselines.yaml" \
    --out "$T/ours-termination-$p" "${common[@]}"
  methods=(--method "ours:$R" --method "ours:$R/seed_*")
  stage "search-$p" avos eval --store "$store" --tasks tasks/search.csv "${methods[@]}" --method random \
    --method random-threshold --method bayesian --baselines-config "$T/ours-search-$p/baselines.yaml" \
    --out "eval-seeds/search-$p" "${common[@]}"
  stage "termination-$p" avos eval-subtasks --kind termination --store "$store" --tasks tasks/approach.csv \
    "${methods[@]}" --method bayesian --method certainty-threshold --method random \
    --baselines-config "$T/ours-termination-$p/baselines.yaml" --out "eval-seeds/termination-$p" "${common[@]}"
done
stage report avos report eval-seeds --out report-seeds
