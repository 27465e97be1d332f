#!/usr/bin/env bash
# Seed spread: train one config with several training seeds, evaluate each run on the same
# EPISODES goals (default 1000) of evaluation seed EVAL_SEED (default 7, which training never
# draws), and print every run's figures with their mean and range. Two runs of one obstacle
# config differ by ~0.03 in success, so a gain smaller than the range is no gain.
#
#   scripts/seeds.sh CONFIG [--set KEY=VALUE ...]
#   SEEDS="1 2 3" scripts/seeds.sh configs/navigate.toml --set motion.bvh_dir=../shared/mocap/bandai-namco-2
#
# Runs go to $RUNS/<config name>-seed<N> (RUNS defaults to checkpoints/seeds); a run folder
# that exists is resumed, so a finished one is only evaluated again and a killed one goes on.
# The --set overrides apply to training and evaluation. Each obstacle run takes ~25 minutes
# alone on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -lt 1 ]; then
  echo "usage: scripts/seeds.sh CONFIG [--set KEY=VALUE ...]" >&2
  exit 2
fi
config=$1
shift
seeds=${SEEDS:-1 2 3}
episodes=${EPISODES:-1000}
eval_seed=${EVAL_SEED:-7}
runs=${RUNS:-checkpoints/seeds}
cargo build --release --quiet
mmrl=target/release/mmrl
name=$(basename "$config" .toml)
mkdir -p "$runs"
reports=()
for seed in $seeds; do
  run=$runs/$name-seed$seed
  resume=()
  if [ -d "$run/checkpoints" ]; then resume=(--resume); fi
  echo "== train $config, seed $seed -> $run" >&2
  "$mmrl" --config "$config" --out "$run" "${resume[@]}" --set "experiment.seed=$seed" "$@" --quiet >&2
  report=$run/eval-seed$eval_seed-$episodes.json
  echo "== eval $run: $episodes episodes of seed $eval_seed" >&2
  "$mmrl" eval --checkpoint "$run" --episodes "$episodes" --seed "$eval_seed" --json "$@" > "$report"
  reports+=("$seed=$report")
done
python3 - "${reports[@]}" <<'EOF'
import json, sys
rows = []
for arg in sys.argv[1:]:
    seed, path = arg.split("=", 1)
    d = json.load(open(path))
    rows.append((seed, {
        "success": d["success_rate"],
        "collisions": d["collision_rate"],
        "timeouts": d["timeout_rate"],
        "time to goal (s)": d["mean_time_to_success_s"] or float("nan"),
        "standing share": d["standing_share"],
        "longest stand (s)": d["longest_stand_s"],
        "feet / raw clips": d["foot_sliding_cm_per_s"] / d["raw_foot_sliding_cm_per_s"],
    }))
keys = list(rows[0][1])
print("| training seed | " + " | ".join(keys) + " |")
print("|---" * (len(keys) + 1) + "|")
for seed, r in rows:
    print(f"| {seed} | " + " | ".join(f"{r[k]:.3f}" for k in keys) + " |")
means = [sum(r[k] for _, r in rows) / len(rows) for k in keys]
spans = [(min(r[k] for _, r in rows), max(r[k] for _, r in rows)) for k in keys]
print("| **mean** | " + " | ".join(f"**{m:.3f}**" for m in means) + " |")
print("| range | " + " | ".join(f"{lo:.3f}-{hi:.3f}" for lo, hi in spans) + " |")
EOF
