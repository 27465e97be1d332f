#!/usr/bin/env python3
"""The goal task trained by three PPO implementations, side by side: mmrl's own trainer,
Stable-Baselines3 and RLlib (on a local Ray cluster, or any cluster with --address).

Each trains the Python env of mmrl's package (mmrl's trainer its own Rust envs), with the
same network (2 x 32, tanh) and the same budget of env steps; the peers keep their PPO
defaults otherwise (SB3 with VecNormalize, as its zoo runs continuous control; mmrl's config
normalizes observations and rewards too). Reported per trainer: wall time until the last 100 finished training episodes
reach 0.95 success (judged after each update), and the trained policy's success and mean
time to the goal on the same 200 goals (`mmrl eval --episodes 200 --seed 7`).

    pip install ./python torch stable-baselines3==2.9.* "ray[rllib]==2.60.*"
    cargo build --release
    python3 scripts/peers.py                    # all three; prints one JSON line each
    python3 scripts/peers.py --only rllib --address auto   # RLlib on a running Ray cluster

Benchmark, not test: minutes per trainer on 2 cores.
"""

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import mmrl

ROOT = Path(__file__).resolve().parents[1]
TARGET = 0.95
WINDOW = 100
EVAL_SEED, EVAL_EPISODES = 7, 200
HIDDEN = [32, 32]


class SuccessWindow:
    """The last WINDOW finished episodes' success; when it first reaches TARGET."""

    def __init__(self):
        self.recent = collections.deque(maxlen=WINDOW)
        self.start = time.perf_counter()
        self.reached_s = None
        self.reached_steps = None

    def add(self, successes):
        self.recent.extend(bool(s) for s in successes)

    def after_update(self, steps, wall_s=None):
        """Judged once per update, as mmrl's metrics.csv rows are."""
        full = len(self.recent) == WINDOW
        if self.reached_s is None and full and np.mean(self.recent) >= TARGET:
            self.reached_s = time.perf_counter() - self.start if wall_s is None else wall_s
            self.reached_steps = steps

    @property
    def rate(self):
        return float(np.mean(self.recent)) if self.recent else None


def evaluate(act):
    """`act(obs) -> action` on the 200 goals of `mmrl eval --seed 7`."""
    env = mmrl.make("goal", teacher=False)
    successes, times = [], []
    for episode in range(EVAL_EPISODES):
        obs, _ = env.reset(seed=EVAL_SEED) if episode == 0 else env.reset()
        while True:
            obs, _, terminated, truncated, info = env.step(act(obs))
            if terminated or truncated:
                successes.append(info["success"])
                if info["success"]:
                    times.append(info["time_to_goal_s"])
                break
    return {
        "eval_success": float(np.mean(successes)),
        "eval_time_to_goal_s": float(np.mean(times)) if times else None,
    }


def run_mmrl(args, teacher=True):
    """mmrl's trainer on configs/goal.toml (with its teacher term, or pure PPO), its window
    rebuilt from metrics.csv."""
    binary = ROOT / "target" / "release" / "mmrl"
    out = Path(tempfile.mkdtemp(prefix="peers-mmrl-"))
    overrides = [f"ppo.total_steps={args.steps}", f"experiment.seed={args.seed}"]
    if not teacher:
        overrides.append("ppo.teacher_coef=0")
    sets = [x for o in overrides for x in ("--set", o)]
    started = time.perf_counter()
    subprocess.run([str(binary), "--config", "configs/goal.toml", "--out", str(out), *sets], check=True, cwd=ROOT)
    total_s = time.perf_counter() - started
    window = SuccessWindow()
    import csv

    with open(out / "metrics.csv") as f:
        for row in csv.DictReader(f):
            episodes = int(row["episodes"] or 0)
            if episodes:
                wins = round(float(row["success_rate"]) * episodes)
                window.add([True] * wins + [False] * (episodes - wins))
            window.after_update(int(row["steps"]), wall_s=float(row["wall_time_s"]))
    report = subprocess.run(
        [str(binary), "eval", "--checkpoint", str(out), "--episodes", str(EVAL_EPISODES), "--seed", str(EVAL_SEED), "--json"],
        check=True,
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    summary = json.loads(report.stdout)
    return {
        "trainer": "mmrl" if teacher else "mmrl, no teacher",
        "time_to_target_s": window.reached_s,
        "steps_to_target": window.reached_steps,
        "train_wall_s": total_s,
        "final_window_success": window.rate,
        "eval_success": summary["success_rate"],
        "eval_time_to_goal_s": summary["mean_time_to_success_s"],
    }


def run_sb3(args):
    """Stable-Baselines3 PPO: its defaults, 2 x 32 tanh, 16 envs x 128 steps (its default
    2048 samples per update), VecNormalize."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(args.threads)
    envs = VecNormalize(make_vec_env(lambda: mmrl.make("goal", teacher=False), n_envs=16, seed=args.seed))
    window = SuccessWindow()

    class Track(BaseCallback):
        def _on_training_start(self):
            window.start = time.perf_counter()

        def _on_step(self):
            window.add(i["success"] for i, d in zip(self.locals["infos"], self.locals["dones"]) if d)
            return not (args.stop_at_target and window.reached_s is not None)

        def _on_rollout_end(self):
            # Judged before the update that follows, one update late as mmrl's rows are not:
            # the next rollout's end includes that update's time.
            window.after_update(self.num_timesteps)

    model = PPO(
        "MlpPolicy",
        envs,
        n_steps=128,
        policy_kwargs=dict(net_arch=HIDDEN, activation_fn=torch.nn.Tanh),
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    started = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=Track())
    total_s = time.perf_counter() - started
    envs.training = False

    def act(obs):
        action, _ = model.predict(envs.normalize_obs(obs[None]), deterministic=True)
        return action[0]

    return {
        "trainer": "stable-baselines3",
        "time_to_target_s": window.reached_s,
        "steps_to_target": window.reached_steps,
        "train_wall_s": total_s,
        "final_window_success": window.rate,
        **evaluate(act),
    }


def run_rllib(args):
    """RLlib PPO (new API stack): its defaults, 2 x 32 tanh, env runners on the Ray cluster."""
    import ray
    import torch
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.callbacks.callbacks import RLlibCallback
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.utils.spaces.space_utils import unsquash_action
    from ray.tune.registry import register_env

    ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    register_env("mmrl-goal", lambda _: mmrl.make("goal", teacher=False))

    class Success(RLlibCallback):
        def on_episode_end(self, *, episode, metrics_logger, **kwargs):
            success = float(episode.get_infos()[-1].get("success", False))
            metrics_logger.log_value("goal_successes", success, reduce="sum", clear_on_reduce=True)
            metrics_logger.log_value("goal_episodes", 1.0, reduce="sum", clear_on_reduce=True)

    config = (
        PPOConfig()
        .environment("mmrl-goal")
        .env_runners(num_env_runners=args.env_runners)
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=HIDDEN, fcnet_activation="tanh"))
        .callbacks(Success)
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    window = SuccessWindow()
    steps = 0
    while steps < args.steps:
        result = algo.train()
        runners = result.get("env_runners", {})
        steps = int(runners.get("num_env_steps_sampled_lifetime", steps + 1))
        # A sum over no episode (none ended in the iteration) comes back as NaN.
        episodes = int(np.nan_to_num(runners.get("goal_episodes", 0.0)))
        wins = int(round(np.nan_to_num(runners.get("goal_successes", 0.0))))
        window.add([True] * wins + [False] * (episodes - wins))
        window.after_update(steps)
        print(f"rllib: {steps} steps, {time.perf_counter() - window.start:.0f} s, success {window.rate}", file=sys.stderr, flush=True)
        if args.stop_at_target and window.reached_s is not None:
            break
    total_s = time.perf_counter() - window.start
    module = algo.get_module()
    space = mmrl.make("goal", teacher=False).action_space

    def act(obs):
        with torch.no_grad():
            out = module.forward_inference({"obs": torch.as_tensor(obs[None], dtype=torch.float32)})
        mean = out["action_dist_inputs"][0, : space.shape[0]].numpy()
        # RLlib's policies act in [-1, 1] and the env runner unsquashes to the Box.
        return unsquash_action(mean, space)

    report = {
        "trainer": "rllib",
        "time_to_target_s": window.reached_s,
        "steps_to_target": window.reached_steps,
        "train_wall_s": total_s,
        "final_window_success": window.rate,
        **evaluate(act),
    }
    algo.stop()
    ray.shutdown()
    return report


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", choices=["mmrl", "mmrl-ppo", "sb3", "rllib"], action="append")
    parser.add_argument("--steps", type=int, default=1_000_000, help="env steps each trainer gets")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--threads", type=int, default=os.cpu_count())
    parser.add_argument("--address", default=None, help="a Ray cluster's address (default: a local one)")
    parser.add_argument("--env-runners", type=int, default=2, help="RLlib env runners")
    parser.add_argument(
        "--stop-at-target", action="store_true", help="end each peer's training when it reaches 0.95 (then evaluate)"
    )
    args = parser.parse_args()
    runs = {
        "mmrl": run_mmrl,
        "mmrl-ppo": lambda args: run_mmrl(args, teacher=False),
        "sb3": run_sb3,
        "rllib": run_rllib,
    }
    for name in args.only or list(runs):
        print(json.dumps({"steps_budget": args.steps, **runs[name](args)}), flush=True)


if __name__ == "__main__":
    sys.exit(main())
