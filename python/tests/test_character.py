"""mmrl.Character: an exported bundle played from Python as a game plays it."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import mmrl

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def goal_bundle(tmp_path_factory):
    """The shipped goal policy, exported by the release `mmrl` binary."""
    binary = Path(os.environ.get("MMRL_BIN", ROOT / "target" / "release" / "mmrl"))
    if not binary.exists():
        pytest.skip(f"{binary} is not built (cargo build --release): no bundle to load")
    out = tmp_path_factory.mktemp("bundle") / "goal"
    checkpoint = ROOT / "checkpoints" / "pretrained" / "goal"
    subprocess.run(
        [str(binary), "export", "--checkpoint", str(checkpoint), "--out", str(out), "--golden", "10"],
        check=True,
        capture_output=True,
    )
    return out


def walk_to(character, goal, seconds, dt=1.0 / 60.0):
    character.set_goal(*goal)
    for _ in range(int(seconds / dt)):
        character.step(dt)
        if character.state()["goals_reached"]:
            break
    return character.state()


def test_character_walks_to_its_goal(goal_bundle):
    character = mmrl.Character(str(goal_bundle))
    character.reset(0.0, 0.0, 0.0)
    state = walk_to(character, (3.0, 4.0), seconds=20.0)
    assert state["goals_reached"] == 1
    assert np.hypot(state["root"][0] - 3.0, state["root"][1] - 4.0) < 1.0
    pose = character.pose(interpolated=True)
    names = character.skeleton()["names"]
    assert pose["local_rotations"].shape == (len(names), 4)
    np.testing.assert_allclose(np.linalg.norm(pose["local_rotations"], axis=1), 1.0, atol=1e-4)


def test_character_steps_with_an_outside_policy(goal_bundle):
    """A policy run outside mmrl reads observe() and answers step_with_action()."""
    character = mmrl.Character(str(goal_bundle))
    character.reset(0.0, 0.0, 0.0)
    character.set_goal(2.0, 0.0)
    obs = character.observe()
    assert obs.dtype == np.float32 and obs.ndim == 1
    character.step_with_action(np.zeros(12, np.float32))
    with pytest.raises(RuntimeError, match="12 finite numbers"):
        character.step_with_action(np.full(12, np.nan, np.float32))


def test_character_refuses_bad_input(goal_bundle):
    with pytest.raises(ValueError):
        mmrl.Character(str(goal_bundle.parent / "missing"))
    character = mmrl.Character(str(goal_bundle))
    with pytest.raises(RuntimeError, match="dt must be"):
        character.step(5.0)
    with pytest.raises(RuntimeError, match="no obstacles"):
        character.set_boxes(np.zeros((1, 7), np.float32))
    with pytest.raises(ValueError, match=r"expected \[n, 7\]"):
        character.set_boxes(np.zeros((1, 3), np.float32))
    with pytest.raises(RuntimeError, match="no obstacles"):
        character.set_static_boxes(np.zeros((1, 7), np.float32))
