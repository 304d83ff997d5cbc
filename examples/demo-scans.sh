#!/usr/bin/env bash
# The demo's round of docs/results/demo.md ("More training scans for the demo?"): the `small` world with 3 (today's
# demo), 6 and 9 training scans (one and two further homes of each difficulty), a GT and a selective-search agent
# each as `avos demo` trains them (seed 0, 2M env steps), and `avos choose` over the sizes on the held-out
# validation scans. No test task is made or run: the demo's own test verdict comes from `avos demo` on the size
# chosen. From an empty folder:
#
#   mkdir demo-scans && cd demo-scans && ../examples/demo-scans.sh   # about an hour on 2 cores
#
# Every stage resumes where it stopped; a finished stage leaves done/NAME and is skipped on a rerun.
set -euo pipefail
CONFIGS=${CONFIGS:-$(cd "$(dirname "$0")/../configs" && pwd)}
PRESET=small; W=worlds
mkdir -p done

# shellcheck source=examples/stages.sh
source "$(dirname "$0")/stages.sh"

stage world-9 make_world 9
stage world-6 make_world 6 9
stage world-3 make_world 3 9
# one classifier for every size, today's demo's (trained on the 3-scan world), so that the sizes differ in the
# scans the agents learn from only
stage classifier avos train-classifier --products "$W/small-3/products" --world "$W/small-3" --out classifier.pt
for kind in gt ss; do
  stage "$kind-store-9" cache "$kind" 9
  stage "$kind-store-6" cache "$kind" 6 9
  stage "$kind-store-3" cache "$kind" 3 9
done

# the two agents of a size side by side, one core each (the configs train on one thread)
for n in 3 6 9; do
  stage "gt-$n-train" train_run "runs/gt-$n" 1 "stores/gt-$n" "$CONFIGS/pqn-tuned.yaml" 2000000 --set train.seed=0 &
  gt=$!
  stage "ss-$n-train" train_run "runs/ss-$n" 1 "stores/ss-$n" "$CONFIGS/pqn.yaml" 2000000 --set train.seed=0 &
  ss=$!
  wait $gt && wait $ss
done
choose gt-choose done/gt-choose.txt runs/gt-3 runs/gt-6 runs/gt-9
choose ss-choose done/ss-choose.txt runs/ss-3 runs/ss-6 runs/ss-9
