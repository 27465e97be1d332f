#!/usr/bin/env bash
# Obstacle-task benchmark: success / collisions of the planner that sees every box
# (`mmrl bench oracle`), the scripted baseline (`mmrl baseline`) and a trained policy
# (`mmrl eval`) on the same EPISODES goals (default 1000) of seed 7, at the default setting,
# the field of the original authors' code (boxes of 1-2 m in 60 x 60 m, up to 0.7 m/s), the
# old dynamics (boxes that sweep over the character), faster, denser and still boxes.
# docs/results.md's obstacle table is its output.
#
#   scripts/obstacle_settings.sh RUN_OR_CHECKPOINT [--set KEY=VALUE ...]
#   scripts/obstacle_settings.sh RUN --set motion.bvh_dir=../shared/mocap/bandai-namco-2
#
# The policy runs its checkpoint's config, the planner and the baseline configs/obstacles.toml;
# the --set overrides apply to all three (the policy's database must be the one it was
# trained on). Prints a Markdown table; about 15 minutes on the synthetic database.
# POLICY_ONLY=1 skips the planner and the baseline (they do not depend on the policy, and
# docs/results.md has their columns): about 2 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -lt 1 ]; then
  echo "usage: scripts/obstacle_settings.sh RUN_OR_CHECKPOINT [--set KEY=VALUE ...]" >&2
  exit 2
fi
checkpoint=$1
shift
cargo build --release --quiet
mmrl=target/release/mmrl
config=configs/obstacles.toml
# A bad checkpoint fails here with mmrl's one-line error, not after minutes of evaluation.
$mmrl inspect "$checkpoint" > /dev/null
settings=(
  "default (200 boxes below 0.5 m/s)|"
  "the authors' field|task.obstacle_max_length=2 task.obstacle_width=[1,2] task.area_size=60 task.obstacle_max_speed=0.7"
  "boxes sweep over the character|task.boxes_yield=false"
  "boxes up to 1.0 m/s|task.obstacle_max_speed=1.0"
  "300 boxes|task.obstacle_count=300"
  "still boxes|task.obstacle_max_speed=0"
)
episodes=${EPISODES:-1000}
# Runs an mmrl command that prints a JSON summary, and prints its "success / collisions".
rates() {
  "$mmrl" "$@" | python3 -c 'import json, sys
d = json.load(sys.stdin)
print("%.3f / %.3f" % (d["success_rate"], d["collision_rate"]))'
}
echo "| setting | \`--set\` | planner seeing every box | scripted baseline | policy |"
echo "|---|---|---|---|---|"
for entry in "${settings[@]}"; do
  label=${entry%%|*}
  key=${entry#*|}
  extra=("$@")
  shown="—"
  if [ -n "$key" ]; then
    for k in $key; do extra+=(--set "$k"); done
    shown="\`$key\`"
  fi
  common=(--episodes "$episodes" --seed 7 --json "${extra[@]}")
  oracle="—"
  baseline="—"
  if [ -z "${POLICY_ONLY:-}" ]; then
    oracle=$(rates bench oracle --config "$config" "${common[@]}")
    baseline=$(rates baseline --config "$config" "${common[@]}")
  fi
  policy=$(rates eval --checkpoint "$checkpoint" "${common[@]}")
  echo "| $label | $shown | $oracle | $baseline | $policy |"
done
