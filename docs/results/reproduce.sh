#!/usr/bin/env bash
# Reproduce docs/results/benchmark.md: every controller on the same 500 held-out episodes
# (seeds 10000..10499), one process per controller (one thread), then one table.
# Usage: bash docs/results/reproduce.sh [NAME ...]   (default: every controller; NAMEs evaluate
# only those and re-render the table from the saved files). About 20 min on a 2-core machine.
#
# Only the published checkpoints are tracked (checkpoints/dagger, bc, ppo, sac, td3). A controller
# whose checkpoint is missing is not evaluated: the table then uses its saved evaluation in
# docs/results/evaluations/NAME.json, or leaves it out when there is none; the script says which.
# docs/results/README.md, "Rebuilding the other checkpoints", has the command for each of them.
set -euo pipefail
cd "$(dirname "$0")/../.."
MG=${MG:-.venv/bin/morph-gym}
OUT=docs/results/evaluations
mkdir -p "$OUT"
# name kind model
SPECS=(
  "nmpc nmpc -"
  "dagger dagger checkpoints/dagger"
  "dagger_seed1 dagger checkpoints/dagger_seed1"
  "dagger_seed2 dagger checkpoints/dagger_seed2"
  "dagger_12net dagger checkpoints/dagger_12net"
  "dagger_3net dagger checkpoints/dagger_3net"
  "bc bc checkpoints/bc"
  "ppo ppo checkpoints/ppo"
  "ppo_seed1 ppo checkpoints/ppo_seed1"
  "ppo_seed2 ppo checkpoints/ppo_seed2"
  "ppo_penalty50 ppo checkpoints/ppo_penalty50"
  "ppo_expert_resets ppo checkpoints/ppo_expert_resets"
  "ppo_expert_resets_seed1 ppo checkpoints/ppo_expert_resets_seed1"
  "ppo_expert_resets_seed2 ppo checkpoints/ppo_expert_resets_seed2"
  "sac sac checkpoints/sac"
  "sac_seed1 sac checkpoints/sac_seed1"
  "td3 td3 checkpoints/td3"
  "td3_seed1 td3 checkpoints/td3_seed1"
  "td3_seed2 td3 checkpoints/td3_seed2"
  "random random -"
)
want=" ${*:-} "
results=()
for spec in "${SPECS[@]}"; do
  set -- $spec
  name=$1 kind=$2 model=$3
  if [[ "$want" == "  " || "$want" == *" $name "* ]]; then
    if [[ "$model" != "-" && ! -e "$model" ]]; then
      if [[ -f "$OUT/$name.json" ]]; then
        echo "== $name: no checkpoint at $model, the table uses the saved $OUT/$name.json" >&2
      else
        echo "== $name: no checkpoint at $model and no saved evaluation, left out of the table" >&2
      fi
      echo "   (rebuild it: docs/results/README.md, \"Rebuilding the other checkpoints\")" >&2
    else
      args=(--policy "$kind" --episodes 500 --seed 10000 --output "$OUT/$name.json")
      [[ "$model" != "-" ]] && args+=(--model "$model")
      echo "== $name" >&2
      OMP_NUM_THREADS=1 "$MG" evaluate "${args[@]}" > /dev/null
    fi
  fi
  [[ -f "$OUT/$name.json" ]] && results+=(--results "$name=$OUT/$name.json")
done
"$MG" benchmark --episodes 500 --seed 10000 --controllers $(for r in "${results[@]}"; do
  [[ "$r" == --results ]] || echo "${r%%=*}"; done) "${results[@]}" > /dev/null
echo "wrote docs/results/benchmark.md" >&2
