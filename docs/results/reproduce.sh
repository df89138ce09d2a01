#!/usr/bin/env bash
# Reproduce docs/results/benchmark.md: every controller on the same 500 held-out episodes
# (seeds 10000..10499), one process per controller (one thread), then one table.
# Usage: bash docs/results/reproduce.sh [NAME ...]   (default: every controller; NAMEs evaluate
# only those and re-render the table from the saved files). About 20 min on a 2-core machine.
#
# bash docs/results/reproduce.sh suite [NAME ...] instead reproduces docs/results/suite.md (+
# suite.json, suite.png): the tracked controllers on 200 held-out episodes of every task tier
# (seeds 10000..10199), one evaluation file per controller and tier in docs/results/suite/ (or its
# shards NAME_TIER_sSEED.json over disjoint seed ranges), then `morph-gym benchmark --suite` over
# them. About 25 min on a 2-core machine.
#
# Only the published checkpoints are tracked (checkpoints/dagger, bc, ppo, ppo_from_dagger, sac,
# td3, and the all-tier students). A controller
# whose checkpoint is missing is not evaluated: the table then uses its saved evaluation in
# docs/results/evaluations/NAME.json, or leaves it out when there is none; the script says which.
# docs/results/README.md, "Rebuilding the other checkpoints", has the command for each of them.
set -euo pipefail
cd "$(dirname "$0")/../.."
MG=${MG:-.venv/bin/morph-gym}
PY=${PY:-.venv/bin/python}
OUT=docs/results/evaluations
# "name kind model" for each named controller (default: the suite's), from the benchmark's
# DEFAULT_MODELS ("-": no checkpoint)
# and "sensor" for the controllers that fly from the onboard sensors (CONTROLLER_OVERRIDES): their
# evaluations are the depth report's (docs/results/depth/runs/clean/ENV_ID/NAME.json)
specs() {
  "$PY" -c 'import sys
from morph_gym_baselines.benchmark import CONTROLLER_OVERRIDES as O, DEFAULT_MODELS as M
from morph_gym_baselines.benchmark import SUITE_CONTROLLERS as S
for n in sys.argv[1:] or S:
    print(n, M[n][0], M[n][1] or "-", "sensor" if n in O else "-")' "$@"
}
mkdir -p "$OUT"
if [[ "${1:-}" == suite ]]; then
  shift
  SOUT=docs/results/suite
  mkdir -p "$SOUT"
  listed=$(specs)                               # the suite's controllers (SUITE_CONTROLLERS)
  mapfile -t SUITE <<< "$listed"
  TIER_IDS=("standard MorphEntrance-v0" "sequence MorphEntranceSequence-v0"
            "tight MorphEntranceTight-v0" "noisy MorphEntranceNoisy-v0")
  want=" ${*:-} "
  results=() names=()
  for spec in "${SUITE[@]}"; do
    set -- $spec
    name=$1 kind=$2 model=$3 sensor=$4
    if [[ "$model" != "-" && ! -e "$model" ]]; then
      echo "== $name: no checkpoint at $model, left out" >&2
      continue
    fi
    names+=("$name")
    for tier_spec in "${TIER_IDS[@]}"; do
      set -- $tier_spec
      tier=$1 env_id=$2
      file="$SOUT/${name}_$tier.json"
      if [[ "$sensor" == sensor ]]; then
        file="docs/results/depth/runs/clean/$env_id/$name.json"
        if [[ "$want" == "  " || "$want" == *" $name "* || ! -e "$file" ]]; then
          echo "== $name on $tier (depth report)" >&2
          "$PY" -m morph_gym_baselines.depth_report --students "$name" --conditions clean > /dev/null
        fi
        results+=(--results "$name@$tier=$file")
        continue
      fi
      if [[ "$want" == "  " || "$want" == *" $name "* ]]; then
        args=(--policy "$kind" --episodes 200 --seed 10000 --env-id "$env_id" --output "$file")
        [[ "$model" != "-" ]] && args+=(--model "$model")
        echo "== $name on $tier" >&2
        rm -f "$SOUT/${name}_${tier}"_s*.json        # one run replaces its shards
        OMP_NUM_THREADS=1 "$MG" evaluate "${args[@]}" > /dev/null
      fi
      # the file, or the shards of it (NAME_TIER_sSEED.json) evaluated over disjoint seed ranges
      files=$( (ls "$file" "$SOUT/${name}_${tier}"_s*.json 2>/dev/null || true) | paste -sd, -)
      [[ -n "$files" ]] && results+=(--results "$name@$tier=$files")
    done
  done
  "$MG" benchmark --suite --episodes 200 --seed 10000 --controllers "${names[@]}" \
    "${results[@]}" > /dev/null
  echo "wrote docs/results/suite.md" >&2
  exit 0
fi
# the table's rows, in order
listed=$(specs nmpc dagger dagger_seed1 dagger_seed2 dagger_12net dagger_3net dagger_tiers dagger_tiers_single bc ppo \
  ppo_seed1 ppo_seed2 ppo_from_dagger sac td3 td3_seed1 td3_seed2 sac_seed1 sac_seed2 sac_nstep \
  sac_nstep_seed1 sac_nstep_seed2 random)
mapfile -t SPECS <<< "$listed"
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
