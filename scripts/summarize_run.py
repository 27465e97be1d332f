#!/usr/bin/env python3
"""Summarize a training run's metrics.csv: when did it first reach a success rate?

Usage: summarize_run.py RUN_DIR [--threshold 0.95] [--window 5]
Prints one JSON object: steps and wall time at which the success rate, averaged over the
last WINDOW updates that finished episodes, first reached THRESHOLD; and the final row.
"""
import argparse
import csv
import json
import os

parser = argparse.ArgumentParser()
parser.add_argument("run")
parser.add_argument("--threshold", type=float, default=0.95)
parser.add_argument("--window", type=int, default=5)
args = parser.parse_args()

rows = list(csv.DictReader(open(os.path.join(args.run, "metrics.csv"))))
recent = []
reached = None
for r in rows:
    if r["success_rate"] != "":
        recent = (recent + [float(r["success_rate"])])[-args.window:]
    if reached is None and len(recent) == args.window and sum(recent) / len(recent) >= args.threshold:
        reached = {"steps": int(r["steps"]), "wall_time_s": float(r["wall_time_s"]), "update": int(r["update"])}
last = rows[-1]
print(json.dumps({
    "run": args.run,
    "threshold": args.threshold,
    "window_updates": args.window,
    "reached": reached,
    "final": {k: last[k] for k in ("update", "steps", "wall_time_s", "mean_return", "success_rate", "mean_episode_length", "steps_per_s")},
}, indent=2))
