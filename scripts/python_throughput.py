#!/usr/bin/env python3
"""Steps per second of mmrl's vector env from Python (random actions), beside
`mmrl bench env` (one thread; the scripted controller, and random actions as Python's)
on the same task, in one run. Random queries cost the exact search more than the
controller's, which stay near the database's frames.

    pip install ./python && cargo build --release
    python3 scripts/python_throughput.py [--task goal] [--envs 8] [--seconds 5]

Prints one JSON line per thread count: Python's steps/s, the bench's, and their ratio.
"""

import argparse
import json
import subprocess
import time
from pathlib import Path

import numpy as np

import mmrl

ROOT = Path(__file__).resolve().parents[1]


def python_steps_per_s(task, envs, threads, seconds):
    vec = mmrl.make_vec(task, envs, threads=threads, copy=False, teacher=False, seed=1)
    rng = np.random.default_rng(0)
    space = vec.single_action_space
    actions = rng.uniform(space.low, space.high, size=(64, envs, space.shape[0])).astype(np.float32)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for a in actions:
            vec.step(a)
        steps += len(actions) * envs
    return steps / (time.perf_counter() - start)


def bench_env(task, seconds, random_actions):
    command = [str(ROOT / "target/release/mmrl"), "bench", "env", "--config", f"configs/{task}.toml"]
    command += ["--seconds", str(seconds), "--json"] + (["--random-actions"] if random_actions else [])
    out = subprocess.run(
        command,
        check=True,
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout)["steps_per_s"]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--task", default="goal", choices=mmrl.TASKS)
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    for threads in args.threads:
        scripted = bench_env(args.task, args.seconds, random_actions=False)
        random = bench_env(args.task, args.seconds, random_actions=True)
        python = python_steps_per_s(args.task, args.envs, threads, args.seconds)
        report = {
            "task": args.task,
            "envs": args.envs,
            "threads": threads,
            "python_steps_per_s": round(python),
            "bench_env_scripted_steps_per_s": round(scripted),
            "bench_env_random_steps_per_s": round(random),
            "ratio_to_scripted": round(python / scripted, 3),
            "ratio_to_random": round(python / random, 3),
        }
        print(json.dumps(report), flush=True)


if __name__ == "__main__":
    main()
