"""The Gymnasium contract of mmrl's environments: the checker, seeding, the vector env's
agreement with the single env, and what bad input raises."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mmrl


# What the checker says of every mmrl env and why it stays: the action space is the query's
# own normalized range, not [-1, 1]; the goal's distance and the pose have no bound.
ADVISORY = ("we recommend using a symmetric and normalized space", "minimum value is -infinity", "maximum value is infinity")


@pytest.mark.parametrize("task", mmrl.TASKS)
def test_check_env_passes(task):
    env = gymnasium.make(f"mmrl/{task.capitalize()}-v0", render_mode="rgb_array").unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=False)
    others = [str(w.message) for w in caught if not any(a in str(w.message) for a in ADVISORY)]
    assert others == [], others
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    # The character is drawn: the frame is not the bare ground.
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3


def test_registered_ids_make_the_task():
    env = gymnasium.make("mmrl/Goal-v0")
    obs, _ = env.reset(seed=3)
    assert obs.shape == (17,)
    assert env.unwrapped.task == "goal"


def test_spaces_follow_the_config():
    env = mmrl.make("navigate")
    layout = env.unwrapped.layout
    assert env.observation_space.shape == (layout.grid_size + layout.state + layout.critic,)
    assert env.action_space.shape == (12,)
    low, high = env.action_space.low, env.action_space.high
    assert np.all(np.isfinite(low)) and np.all(low < high)
    obs, info = env.reset(seed=1)
    grid, state, critic = layout.split(obs)
    assert grid.shape == layout.grid and state.shape == (layout.state,)
    # The navigate config trains with its teacher, so its action is in info.
    assert info["teacher_action"].shape == (12,)
    assert "teacher_action" not in mmrl.make("goal", teacher=False).reset(seed=1)[1]


def test_reset_seed_gives_eval_episodes_in_order():
    env = mmrl.make("goal")
    first, _ = env.reset(seed=7)
    second, _ = env.reset()
    again, _ = env.reset(seed=7)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, second)


def test_episode_summary_on_the_last_step():
    env = mmrl.make("goal", overrides={"task.max_steps": 5})
    env.reset(seed=2)
    for step in range(5):
        obs, reward, terminated, truncated, info = env.step(np.zeros(12, np.float32))
        if terminated or truncated:
            break
    assert terminated or truncated
    assert info["episode_steps"] == step + 1
    assert isinstance(info["success"], bool) and info["final_distance_m"] >= 0.0
    with pytest.raises(RuntimeError, match="episode ended"):
        env.step(np.zeros(12, np.float32))


def rollout_single(task, seeds, steps, overrides, actions):
    """Each env alone, reset as the vector env resets it (next-step autoreset)."""
    out = []
    for i, seed in enumerate(seeds):
        env = mmrl.make(task, overrides=overrides)
        obs, info = env.reset(seed=seed)
        rows, reset_next = [(obs, 0.0, False, False, info)], False
        for t in range(steps):
            if reset_next:
                obs, info = env.reset()
                rows.append((obs, 0.0, False, False, info))
                reset_next = False
                continue
            obs, reward, terminated, truncated, info = env.step(actions[t, i])
            rows.append((obs, reward, terminated, truncated, info))
            reset_next = terminated or truncated
        out.append(rows)
    return out


@pytest.mark.parametrize(
    "task,overrides,threads",
    [("goal", {"task.max_steps": 30}, 2), ("navigate", {"task.max_steps": 12}, 1), ("path", {"task.max_steps": 25}, 2)],
)
def test_vector_env_equals_single_envs(task, overrides, threads):
    n, steps = 3, 70
    envs = mmrl.make_vec(task, n, overrides=overrides, threads=threads)
    rng = np.random.default_rng(0)
    space = envs.single_action_space
    actions = rng.uniform(space.low, space.high, size=(steps, n, 12)).astype(np.float32)
    singles = rollout_single(task, [11 + i for i in range(n)], steps, overrides, actions)
    obs, info = envs.reset(seed=11)
    ended_episodes = 0
    for t in range(steps + 1):
        for i in range(n):
            s_obs, s_reward, s_term, s_trunc, s_info = singles[i][t]
            np.testing.assert_array_equal(obs[i], s_obs)
            if t > 0:
                assert rewards[i] == np.float32(s_reward)
                assert (terminated[i], truncated[i]) == (s_term, s_trunc)
            if "teacher_action" in s_info:
                np.testing.assert_array_equal(info["teacher_action"][i], s_info["teacher_action"])
            if "episode_steps" in s_info:
                ended_episodes += 1
                assert info["_success"][i]
                for key in ("success", "collision", "timeout", "episode_steps"):
                    assert info[key][i] == s_info[key], key
                np.testing.assert_allclose(info["final_distance_m"][i], s_info["final_distance_m"])
        if t < steps:
            obs, rewards, terminated, truncated, info = envs.step(actions[t])
    assert ended_episodes >= n, "the rollout crosses an autoreset"


def test_vector_env_without_copies_writes_in_place():
    envs = mmrl.make_vec("goal", 2, copy=False, seed=5)
    first, *_ = envs.step(np.zeros((2, 12), np.float32))
    second, *_ = envs.step(np.zeros((2, 12), np.float32))
    assert first is second


def test_bad_input_raises_with_mmrl_message():
    with pytest.raises(ValueError, match="unknown task"):
        mmrl.make("dance")
    with pytest.raises(ValueError, match="unknown field `no_such_key`"):
        mmrl.make("goal", overrides=["task.no_such_key=1"])
    with pytest.raises(ValueError, match="cannot read"):
        mmrl.make("goal", config="/no/such/config.toml")
    env = mmrl.make("goal")
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.zeros(12, np.float32))
    env.reset(seed=1)
    with pytest.raises(ValueError, match=r"shape \(11,\)"):
        env.step(np.zeros(11, np.float32))
    with pytest.raises(TypeError, match="dtype"):
        env.step(np.array(["a"] * 12))
    action = np.zeros(12, np.float32)
    action[4] = np.nan
    with pytest.raises(ValueError, match=r"action\[4\] is NaN"):
        env.step(action)
    envs = mmrl.make_vec("goal", 2, seed=1)
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros((3, 12), np.float32))
    actions = np.zeros((2, 12), np.float32)
    actions[1, 0] = np.inf
    with pytest.raises(ValueError, match=r"actions\[1, 0\] is inf"):
        envs.step(actions)
