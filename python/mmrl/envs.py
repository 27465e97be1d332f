"""The Gymnasium classes around mmrl's native environments."""

from dataclasses import dataclass
from typing import Optional, Tuple

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from mmrl import _native

# The episode summary the step that ends an episode reports, in the native array's column
# order (mmrl._native.VectorEnv.step). time_to_goal_s is NaN without success.
EPISODE_KEYS = (
    "success",
    "collision",
    "timeout",
    "time_to_goal_s",
    "final_distance_m",
    "episode_return",
    "episode_steps",
)
assert len(EPISODE_KEYS) == _native.EPISODE_COLUMNS


@dataclass(frozen=True)
class ObservationLayout:
    """How an observation is laid out (mmrl's ``ObservationSpec``, as the bundle manifest
    has it): first the sensor grid ``grid = (channels, height, width)`` row-major, rows
    forward, if the task has one; then ``state`` numbers (goal or path in the character's
    frame, its pose features, ...); then ``critic`` numbers that only mmrl's value network
    reads (privileged inputs; a policy should not depend on them)."""

    grid: Optional[Tuple[int, int, int]]
    state: int
    critic: int

    @property
    def grid_size(self) -> int:
        return int(np.prod(self.grid)) if self.grid else 0

    def split(self, obs):
        """``(grid or None, state, critic)`` views of one observation (or a batch)."""
        obs = np.asarray(obs)
        g, s = self.grid_size, self.state
        grid = obs[..., :g].reshape(obs.shape[:-1] + tuple(self.grid)) if self.grid else None
        return grid, obs[..., g : g + s], obs[..., g + s :]


def _spaces(layout):
    observation = spaces.Box(layout["observation_low"], layout["observation_high"], dtype=np.float32)
    action = spaces.Box(layout["action_low"], layout["action_high"], dtype=np.float32)
    return observation, action


def _float32(name, value, shape):
    """``value`` as a C-contiguous float32 array of ``shape``; a clear error otherwise."""
    if type(value) is np.ndarray and value.dtype == np.float32 and value.shape == shape and value.flags.c_contiguous:
        return value
    array = np.asarray(value)
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise TypeError(f"{name} has dtype {array.dtype}: mmrl takes real numbers (float32)")
    if array.shape != shape:
        raise ValueError(f"{name} has shape {array.shape}, expected {shape}")
    return np.ascontiguousarray(array, dtype=np.float32)


class MmrlEnv(gymnasium.Env):
    """One mmrl task environment (see :func:`mmrl.make`)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, task, config=None, overrides=None, teacher=None, render_mode=None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: mmrl renders \"rgb_array\" or nothing")
        self._native = _native.Env(task, config, _overrides(overrides), teacher, render_mode is not None)
        info = self._native.layout()
        self.task = task
        self.observation_space, self.action_space = _spaces(info)
        self.layout = ObservationLayout(info["grid"], info["state"], info["critic"])
        self.config = info["config"]
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=round(1.0 / info["step_seconds"]))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, teacher = self._native.reset(seed)
        return obs, _teacher_info(teacher)

    def step(self, action):
        action = _float32("action", action, self.action_space.shape)
        obs, reward, terminated, truncated, episode, teacher = self._native.step(action)
        info = _teacher_info(teacher)
        if episode is not None:
            info.update(episode)
        return obs, float(reward), terminated, truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            return self._native.render()
        return None


class MmrlVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` mmrl environments stepped in Rust threads (see :func:`mmrl.make_vec`)."""

    metadata = {"render_modes": [], "autoreset_mode": None}

    def __init__(self, task, num_envs, config=None, overrides=None, teacher=None, threads=0, copy=True):
        self._native = _native.VectorEnv(task, num_envs, config, _overrides(overrides), teacher, threads)
        info = self._native.layout()
        self.task = task
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(info)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.layout = ObservationLayout(info["grid"], info["state"], info["critic"])
        self.config = info["config"]
        self.copy = copy
        self.render_mode = None
        try:
            from gymnasium.vector import AutoresetMode

            self.metadata = dict(self.metadata, autoreset_mode=AutoresetMode.NEXT_STEP)
        except ImportError:  # gymnasium 1.0 knows only the next-step autoreset
            self.metadata = dict(self.metadata, autoreset_mode="next_step")
        n, o, a = num_envs, info["observation_size"], info["action_size"]
        self._obs = np.zeros((n, o), dtype=np.float32)
        self._rewards = np.zeros(n, dtype=np.float32)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._episodes = np.zeros((n, _native.EPISODE_COLUMNS), dtype=np.float32)
        self._teacher = np.zeros((n, a), dtype=np.float32) if info["taught"] else None

    def reset(self, *, seed=None, options=None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
            self._np_random, self._np_random_seed = gymnasium.utils.seeding.np_random(int(seed))
        else:
            seeds = [None if s is None else int(s) for s in seed]
        self._native.reset(seeds, self._obs, self._teacher)
        info = {}
        if self._teacher is not None:
            info["teacher_action"] = self._out(self._teacher)
            info["_teacher_action"] = np.ones(self.num_envs, dtype=np.bool_)
        return self._out(self._obs), info

    def step(self, actions):
        actions = _float32("actions", actions, self.action_space.shape)
        ended_episodes = self._native.step(
            actions,
            self._obs,
            self._rewards,
            self._terminated,
            self._truncated,
            self._episodes,
            self._teacher,
        )
        info = {}
        if ended_episodes:
            ended = self._terminated | self._truncated
            for k, key in enumerate(EPISODE_KEYS):
                column = self._episodes[:, k]
                if key in ("success", "collision", "timeout"):
                    column = ended & (column == 1.0)
                elif key == "episode_steps":
                    column = np.where(ended, column, 0).astype(np.int64)
                info[key] = column.copy()
                info[f"_{key}"] = ended.copy()
        if self._teacher is not None:
            info["teacher_action"] = self._out(self._teacher)
            info["_teacher_action"] = np.ones(self.num_envs, dtype=np.bool_)
        return (
            self._out(self._obs),
            self._out(self._rewards),
            self._out(self._terminated),
            self._out(self._truncated),
            info,
        )

    def _out(self, array):
        return array.copy() if self.copy else array


def _overrides(overrides):
    if overrides is None:
        return []
    if isinstance(overrides, dict):
        return [f"{k}={_toml_value(v)}" for k, v in overrides.items()]
    if isinstance(overrides, str):
        return [overrides]
    return [str(o) for o in overrides]


def _toml_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def _teacher_info(teacher):
    return {} if teacher is None else {"teacher_action": teacher}
