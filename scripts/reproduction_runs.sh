#!/usr/bin/env bash
# The runs behind docs/reproduction.md: the paper-preset grid, then the one-at-a-time ablation.
# Usage: scripts/reproduction_runs.sh OUT [SEEDS] [INTERVALS]   (resumable: finished runs are kept)
set -euo pipefail
OUT=${1:?output directory}; SEEDS=${2:-3}; N=${3:-10}
CLI=(nice -n 10 .venv/bin/python -m fiasco_sim.cli)
COMMON=(--seeds "$SEEDS" --workers 1 --quiet --set "protocol.n_intervals=$N")
export FIASCO_THREADS=1 OMP_NUM_THREADS=1
# the paper-preset grid: FIASco x 5 strategies, batch SVM x uniform and redistrict
"${CLI[@]}" sweep store_grocery_paper --learner fiasco --acs low_class_weight,uniform,high_cluster_variance,low_cluster_weight,low_cluster_variance "${COMMON[@]}" --out "$OUT/grid_fiasco"
"${CLI[@]}" sweep store_grocery_paper --learner svm --acs uniform,redistrict "${COMMON[@]}" --out "$OUT/grid_svm"
# one setting switched back to this project's choice at a time
SWITCHES=(
  'initial_set:protocol.initial_set="classes"'
  'split:protocol.split="official"'
  'reuse_photos:protocol.reuse_photos=true'
  'spare_containers:protocol.spare_containers="duplicate"'
  'stock:protocol.stock="per_interval"'
  'force_table:navigation.force_table="mod1"'
  'unseen:learner.unseen="first"'
  'pseudo_exemplars:learner.pseudo_exemplars="weighted"'
  'variance_update:learner.variance_update="published"'
)
for acs in low_class_weight uniform high_cluster_variance; do
  for sw in "${SWITCHES[@]}"; do
    name=${sw%%:*}; setting=${sw#*:}
    [[ $acs == uniform && $name == unseen ]] && continue  # uniform reads no statistic
    "${CLI[@]}" sweep store_grocery_paper --learner fiasco --acs "$acs" "${COMMON[@]}" --set "$setting" --out "$OUT/ablation/$acs/$name"
  done
done
