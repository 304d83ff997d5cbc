#!/usr/bin/env bash
# The demo's round of docs/results/demo.md ("A wider termination margin?"): the agent's termination margin chosen
# on the demo's 600 validation tasks from the default nine candidates and four more eager ones, for each of the
# demo's two agents; where validation takes a new one, Table IV's cell on the test tasks with it, against the
# certainty threshold. In the folder of a finished `avos demo`:
#
#   cd avos-demo && ../examples/demo-margins.sh   # a few minutes on 2 cores; its report in report-wide/
#
# Every stage resumes where it stopped; a finished stage leaves done/NAME and is skipped on a rerun.
set -euo pipefail
mkdir -p done
# shellcheck source=examples/stages.sh
source "$(dirname "$0")/stages.sh"

NEW="-80,-60,-40,-30"  # the candidates this round adds to the default nine
WIDE="$NEW,-20,-10,-5,-2.5,0,2.5,5,10,20"
common=(--seed 0 --repeats-random 10 --workers 2)
for p in ss gt; do
  store=stores/$([ "$p" = ss ] && echo selective-search || echo gt)
  wide=thresholds/ours-termination-$p-wide
  # the demo's own candidates are kept (a tuning keeps those already run on the same tasks); the new ones run
  [ -d "$wide" ] || cp -a "thresholds/ours-termination-$p" "$wide"
  stage "margin-$p" avos tune-threshold --store "$store" --tasks 600 --method "ours:runs/$p" --protocol termination \
    --out "$wide" --baselines-config "thresholds/certainty-threshold-$p/baselines.yaml" --thresholds="$WIDE" "${common[@]}"
  chosen=$(python -c "import json, sys; print(json.load(open(sys.argv[1]))['chosen'])" "$wide/tuning.json")
  echo "$p: validation chose the termination margin $chosen"
  if python -c "import sys; sys.exit(float(sys.argv[1]) not in [float(m) for m in sys.argv[2].split(',')])" \
    "$chosen" "$NEW"; then
    stage "termination-$p" avos eval-subtasks --kind termination --store "$store" --tasks tasks/approach.csv \
      --method "ours:runs/$p" --method certainty-threshold --out "eval-wide/termination-$p" \
      --baselines-config "$wide/baselines.yaml" "${common[@]}"
  fi
done
[ ! -d eval-wide ] || stage report avos report eval-wide --out report-wide
