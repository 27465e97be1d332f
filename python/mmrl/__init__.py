"""mmrl from Python: motion matching steered by a policy, as Gymnasium environments.

    import mmrl
    env = mmrl.make("goal")                      # a gymnasium.Env
    obs, info = env.reset(seed=7)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    envs = mmrl.make_vec("navigate", num_envs=8)  # a gymnasium.vector.VectorEnv, Rust threads

    character = mmrl.Character("bundle")          # an exported policy, as a game plays it

Tasks: ``goal``, ``obstacles`` (the paper's sensor), ``navigate`` (a game's obstacle task)
and ``path``; each starts from the repository's ``configs/<task>.toml``. The action is the
12 normalized trajectory numbers of a motion-matching query; the observation is laid out as
``env.unwrapped.layout`` says (see :class:`ObservationLayout`).
"""

from mmrl._native import TASKS, Character
from mmrl.envs import MmrlEnv, MmrlVectorEnv, ObservationLayout

__all__ = ["TASKS", "Character", "MmrlEnv", "MmrlVectorEnv", "ObservationLayout", "make", "make_vec"]


def make(task, config=None, overrides=None, seed=None, teacher=None, render_mode=None):
    """One environment of ``task``.

    ``config``: a TOML file to use instead of the task's own (of the same kind);
    ``overrides``: ``["ppo.num_envs=4", ...]`` or a dict, as ``mmrl --set``; ``seed``: the
    first ``reset`` uses it (episode ``k`` after ``reset(seed=s)`` is ``mmrl eval --seed s``'s
    episode ``k``); ``teacher``: put the scripted teacher's action in ``info["teacher_action"]``
    (default: when the config trains with it); ``render_mode``: ``"rgb_array"`` for a top
    view from ``render()``.
    """
    env = MmrlEnv(task, config=config, overrides=overrides, teacher=teacher, render_mode=render_mode)
    if seed is not None:
        env.reset(seed=seed)
    return env


def make_vec(task, num_envs, config=None, overrides=None, seed=None, teacher=None, threads=0, copy=True):
    """``num_envs`` environments of ``task`` stepped together in Rust threads (``threads``,
    0: every core) with the GIL released; Gymnasium's next-step autoreset. ``copy=False``
    returns the arrays the envs write into (valid until the next step) instead of copies.
    Sub-env ``i`` of ``reset(seed=s)`` plays as ``make(task).reset(seed=s + i)`` would."""
    envs = MmrlVectorEnv(
        task, num_envs, config=config, overrides=overrides, teacher=teacher, threads=threads, copy=copy
    )
    if seed is not None:
        envs.reset(seed=seed)
    return envs


def _register():
    import gymnasium

    for task in TASKS:
        env_id = f"mmrl/{task.capitalize()}-v0"
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="mmrl.envs:MmrlEnv", kwargs={"task": task})


_register()
