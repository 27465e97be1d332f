#!/usr/bin/env bash
# Convergence benchmark: train a task with its default config, then evaluate the policy and
# the scripted baseline on the same 200 goals (seed 7, not used in training).
#
#   scripts/convergence.sh configs/goal.toml [--set KEY=VALUE ...]
#   scripts/convergence.sh configs/obstacles.toml --set motion.bvh_dir=../shared/mocap/bandai-namco-2
#   scripts/convergence.sh configs/path.toml     # also on the shapes of data/paths/
#
# Prints the run summary (steps and wall time to a 0.95 success rate), eval and baseline JSON.
set -euo pipefail
cd "$(dirname "$0")/.."
config=$1
shift
cargo build --release --quiet
mmrl=target/release/mmrl
name=$(basename "$config" .toml)
run=checkpoints/bench-$name-$(date +%Y%m%d-%H%M%S)
echo "== train $config $* -> $run"
$mmrl --config "$config" "$@" --out "$run" --quiet
echo "== time to success"
python3 scripts/summarize_run.py "$run"
echo "== eval (policy, 200 episodes, seed 7)"
$mmrl eval --checkpoint "$run" --episodes 200 --seed 7 --json
echo "== baseline (scripted, same goals)"
$mmrl baseline --config "$config" "$@" --episodes 200 --seed 7 --json
if grep -q 'kind = "obstacles"' "$config"; then
  for setting in "task.obstacle_max_speed=1.0" "task.obstacle_count=300"; do
    echo "== eval unseen: $setting"
    $mmrl eval --checkpoint "$run" --episodes 200 --seed 7 --set "$setting" --json
  done
fi
if grep -q 'kind = "path"' "$config"; then
  echo "== eval on the shipped shapes (data/paths/all.json), policy then baselines"
  $mmrl eval --checkpoint "$run" --paths data/paths/all.json --json
  $mmrl baseline --config "$config" "$@" --paths data/paths/all.json --json
fi
