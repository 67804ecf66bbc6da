"""Rendering: non-blank frames that change as the robot moves, RecordVideo, vector frames."""

import importlib.util

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import gymnasium as gym

from usr_gym.envs import PathFollowingEnv, PathFollowingVectorEnv

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("usr_gym.envs.render") is None,
    reason="usr_gym/envs/render.py (helper F) not there yet",
)

FAST = {"config": {"dt": 0.002}, "decision_interval": 0.5, "max_episode_time": 3.0}


def test_single_env_frame_is_non_blank_and_changes():
    env = PathFollowingEnv(render_mode="rgb_array", path="line", **FAST)
    env.reset(seed=0)
    f0 = env.render()
    assert f0.dtype == np.uint8 and f0.ndim == 3 and f0.shape[2] == 3
    assert len(np.unique(f0.reshape(-1, 3), axis=0)) > 5  # path, robot, cone, water, text
    from usr_gym.envs.render import HEAD_COLOR

    assert np.any(np.all(f0 == np.array(HEAD_COLOR, np.uint8), axis=-1))
    a = env.params_to_action(
        {"alpha": 0.06, "omega": np.pi / 2, "beta": np.pi / 3, "varsigma": 2.0, "kappa": 2.0}
    )
    for _ in range(4):
        env.step(a)
    f1 = env.render()
    assert f1.shape == f0.shape
    assert np.mean(np.any(f1 != f0, axis=-1)) > 0.001


def test_render_without_mode_returns_none():
    env = PathFollowingEnv(**FAST)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_vector_env_renders_each_env_with_its_own_path():
    venv = PathFollowingVectorEnv(3, render_mode="rgb_array", path=("line", "circle"), **FAST)
    venv.reset(seed=0)
    frames = venv.render()
    assert isinstance(frames, tuple) and len(frames) == 3
    assert all(f.dtype == np.uint8 and f.ndim == 3 for f in frames)
    kinds = [s["path"] for s in venv.scenarios]
    if kinds[0] != kinds[1]:
        assert not np.array_equal(frames[0], frames[1])
    venv2 = PathFollowingVectorEnv(3, render_mode="rgb_array", render_envs=1, **FAST)
    venv2.reset(seed=0)
    # a tuple of num_envs frames (so that gymnasium's vector RecordVideo takes it); the envs
    # beyond render_envs share one black frame
    frames2 = venv2.render()
    assert len(frames2) == 3 and frames2[0].any()
    assert frames2[1] is frames2[2] and not frames2[1].any()


def test_record_video_writes_a_file(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.make("usr_gym/PathFollowing-v0", render_mode="rgb_array", **FAST)
    folder = tmp_path / "videos"
    env = gym.wrappers.RecordVideo(env, str(folder), episode_trigger=lambda e: True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, te, tr, _ = env.step(env.action_space.sample())
        done = te or tr
    env.close()
    files = list(folder.glob("*.mp4"))
    assert files and files[0].stat().st_size > 0
