#!/usr/bin/env bash
# Soak benchmark (not a test): trains the obstacle config for MINUTES (default 30) of wall
# time, samples the trainer's resident memory every minute, and kills it (SIGKILL) and
# resumes it KILLS times (default 5) at random moments. At the end it checks that every
# resume started from the latest checkpoint and that metrics.csv holds each update exactly
# once, 1..N, and prints the figures.
#
#   scripts/soak.sh [RUN_DIR] [--set KEY=VALUE ...]
#   MINUTES=30 KILLS=5 SEED=1 scripts/soak.sh /tmp/soak
set -euo pipefail
cd "$(dirname "$0")/.."
RUN=${1:-$(mktemp -d)/soak}
shift || true
MINUTES=${MINUTES:-30}
KILLS=${KILLS:-5}
SEED=${SEED:-1}
BIN=target/release/mmrl
cargo build --release --quiet
[ -e "$RUN" ] && { echo "soak: $RUN exists; give a new folder" >&2; exit 2; }
mkdir -p "$(dirname "$RUN")"
TOTAL_S=$((MINUTES * 60))
LOG="$RUN.log"
# Long enough that the run does not end before the soak does.
ARGS=(--config configs/obstacles.toml --out "$RUN" --quiet --set ppo.total_steps=100000000 "$@")

# Kill moments: KILLS random seconds in [90, TOTAL_S - 60), at least 60 s apart, sorted.
if ((TOTAL_S - 150 <= 60 * (KILLS - 1))); then
  echo "soak: $KILLS kills 60 s apart do not fit in $MINUTES min" >&2
  exit 2
fi
mapfile -t KILL_AT < <(python3 - "$TOTAL_S" "$KILLS" "$SEED" <<'EOF'
import random, sys
total, kills, seed = map(int, sys.argv[1:])
rng = random.Random(seed)
while True:
    at = sorted(rng.randrange(90, total - 60) for _ in range(kills))
    if all(b - a >= 60 for a, b in zip(at, at[1:])):
        print("\n".join(map(str, at)))
        break
EOF
)

latest_update() { # the update count of the checkpoint latest.txt names (0 if none)
  local name
  name=$(cat "$RUN/checkpoints/latest.txt" 2>/dev/null || true)
  [[ $name =~ update_0*([0-9]+) ]] && echo "${BASH_REMATCH[1]}" || echo 0
}
rss_mb() { awk '/^VmRSS/ {printf "%.0f", $2 / 1024}' "/proc/$1/status" 2>/dev/null || echo 0; }

echo "soak: $RUN, ${MINUTES} min, kills at ${KILL_AT[*]} s" | tee "$LOG"
"$BIN" "${ARGS[@]}" >>"$LOG" 2>&1 &
PID=$!
START=$(date +%s)
NEXT_SAMPLE=60
K=0
RESUMES=()
MEMORY=()
while :; do
  NOW=$(($(date +%s) - START))
  if ((NOW >= NEXT_SAMPLE)); then
    MEMORY+=("$((NEXT_SAMPLE / 60)):$(rss_mb "$PID")")
    NEXT_SAMPLE=$((NEXT_SAMPLE + 60))
  fi
  if ((NOW >= TOTAL_S)); then break; fi
  if ((K < KILLS)) && ((NOW >= KILL_AT[K])); then
    kill -KILL "$PID"
    wait "$PID" 2>/dev/null || true
    FROM=$(latest_update)
    ROWS=$(($(wc -l <"$RUN/metrics.csv") - 1))
    "$BIN" "${ARGS[@]}" --resume >>"$LOG" 2>&1 &
    PID=$!
    # The resume must say it starts from that checkpoint.
    sleep 15
    SAID=$(grep -o 'resuming .* from update [0-9]*' "$LOG" | tail -1 | grep -o '[0-9]*$' || true)
    if [[ "$SAID" != "$FROM" ]]; then
      echo "soak: resume $((K + 1)) started from update '${SAID}', not the latest checkpoint's $FROM" >&2
      exit 1
    fi
    RESUMES+=("at ${NOW} s: killed with $ROWS metrics rows; resumed from the latest checkpoint, update $FROM")
    K=$((K + 1))
  fi
  if ! kill -0 "$PID" 2>/dev/null; then
    echo "soak: the trainer exited early (see $LOG)" >&2
    exit 1
  fi
  sleep 1
done
kill -TERM "$PID"
wait "$PID" 2>/dev/null || true

python3 - "$RUN/metrics.csv" <<'EOF' | tee -a "$LOG"
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
updates = [int(r["update"]) for r in rows]
expected = list(range(1, len(updates) + 1))
print(f"metrics.csv: {len(updates)} rows, updates 1..{updates[-1] if updates else 0}",
      "each once, in order" if updates == expected else "GAPS OR DUPLICATES")
sys.exit(0 if updates == expected else 1)
EOF
echo "memory (minute:MB resident): ${MEMORY[*]}" | tee -a "$LOG"
printf '%s\n' "${RESUMES[@]}" | tee -a "$LOG"
