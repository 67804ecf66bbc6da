"""Rendering: non-blank frames that change as the robot moves, RecordVideo, vector frames."""

import importlib.util

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import gymnasium as gym

from usr_gym.envs import PathFollowingEnv, PathFollowingVectorEnv

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("usr_gym.envs.render") is None,
    reason="usr_gym/envs/render.py is not installed",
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


# ---- frame size, sub-interval frames, videos, human mode ----

VIDEO = {"config": {"dt": 0.002}, "decision_interval": 0.5, "max_episode_time": 2.0}


def moviepy_extra_frames() -> tuple[int, ...]:
    """How many frames a clip may have beyond those given: moviepy 2 writes exactly the frames
    it is given; moviepy 1.x (the version pip picks with numpy < 1.25) rounds the clip's
    duration up and may write one more."""
    import moviepy

    return (0, 1) if int(moviepy.__version__.split(".")[0]) < 2 else (0,)


def decode(path):
    """Frames (RGB arrays) and the frame rate of a written video, decoded with PyAV."""
    av = pytest.importorskip("av")
    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        rate = float(stream.average_rate)
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    return frames, rate


def record_five_vector_steps(venv, folder):
    """Reset a video-recording vector env, take 5 random steps (4 to the time limit of VIDEO,
    the 5th resets under NEXT_STEP and ends the video), close it and decode the one video."""
    venv.reset(seed=0)
    for _ in range(5):
        venv.step(venv.action_space.sample())
    venv.close()
    (path,) = folder.glob("*.mp4")
    return decode(path)


def test_width_and_height_set_the_frame_size():
    env = PathFollowingEnv(render_mode="rgb_array", width=160, height=96, **FAST)
    env.reset(seed=0)
    assert env.render().shape == (96, 160, 3)
    for bad in ({"width": 8}, {"height": 9000}):
        with pytest.raises(ValueError, match=r"width|height"):
            PathFollowingEnv(render_mode="rgb_array", **bad, **FAST)
    with pytest.raises(TypeError, match="width"):
        PathFollowingEnv(render_mode="rgb_array", width=100.5, **FAST)
    with pytest.raises(ValueError, match="render_fps"):
        PathFollowingEnv(render_mode="rgb_array_list", render_fps=0.0, **FAST)


def test_rgb_array_list_draws_frames_inside_the_interval_without_changing_the_results():
    listed = PathFollowingEnv(render_mode="rgb_array_list", width=96, height=96, **VIDEO)
    plain = PathFollowingEnv(**VIDEO)
    assert listed.metadata["render_fps"] == pytest.approx(20.0)  # 10 frames per 0.5 s
    assert plain.metadata["render_fps"] == pytest.approx(2.0)
    o1, _ = listed.reset(seed=3)
    o2, _ = plain.reset(seed=3)
    assert len(listed.render()) == 1  # the reset frame
    a = np.random.default_rng(0).uniform(-1, 1, (4, 5)).astype(np.float32)
    for t in range(4):
        o1, r1, *_ = listed.step(a[t])
        o2, r2, *_ = plain.step(a[t])
        # the core stepped in ten parts gives the bits of one call
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2
        frames = listed.render()
        assert len(frames) == 10
        assert all(f.shape == (96, 96, 3) and f.dtype == np.uint8 for f in frames)
        changed = [np.any(frames[j] != frames[j + 1]) for j in range(9)]
        assert all(changed)  # the robot moves (and the time text changes) within the interval
    assert listed.render() == []  # nothing new since the last call
    fps40 = PathFollowingEnv(render_mode="rgb_array_list", render_fps=40, **VIDEO)
    assert fps40.metadata["render_fps"] == pytest.approx(40.0)


def test_next_step_reset_frames_show_the_new_episode():
    venv = PathFollowingVectorEnv(
        2, render_mode="rgb_array_list", width=64, height=64, max_cross_track=0.1, **VIDEO
    )
    venv.reset(seed=0)
    venv.render()
    _, _, te, _, _ = venv.step(np.zeros((2, 5), np.float32))
    assert te.all()
    venv.render()
    venv.step(np.zeros((2, 5), np.float32))  # the NEXT_STEP reset step
    frames = venv.render()
    assert len(frames) == 10
    for env_i in range(2):
        assert all(np.array_equal(f[env_i], frames[-1][env_i]) for f in frames)


def test_record_video_plays_at_real_speed_with_sub_interval_frames(tmp_path):
    pytest.importorskip("moviepy")
    from usr_gym.envs import RecordVideo

    env = gym.make("usr_gym/PathFollowing-v0", render_mode="rgb_array_list", **VIDEO)
    env = RecordVideo(env, str(tmp_path / "v"), episode_trigger=lambda e: e == 0)
    env.reset(seed=0)
    steps = 0
    done = False
    while not done:
        _, _, te, tr, _ = env.step(env.action_space.sample())
        steps += 1
        done = te or tr
    env.close()
    (path,) = (tmp_path / "v").glob("*.mp4")
    frames, rate = decode(path)
    assert steps == 4
    assert rate == pytest.approx(20.0)
    n = 1 + 10 * steps  # the reset frame, then 10 per step
    assert len(frames) - n in moviepy_extra_frames()
    assert n / rate == pytest.approx(steps * 0.5, abs=0.06)  # real speed
    diffs = [np.abs(frames[j].astype(int) - frames[j + 1]).mean() for j in range(len(frames) - 1)]
    assert np.mean(np.array(diffs) > 0.01) > 0.9


@pytest.mark.parametrize("render_envs", [None, 1, 2])
def test_gymnasium_vector_record_video_for_any_render_envs(tmp_path, render_envs):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers.vector import RecordVideo

    venv = PathFollowingVectorEnv(
        3, render_mode="rgb_array", width=64, height=64, render_envs=render_envs, **VIDEO
    )
    venv = RecordVideo(venv, str(tmp_path / "v"), episode_trigger=lambda e: e == 0)
    frames, rate = record_five_vector_steps(venv, tmp_path / "v")
    assert rate == pytest.approx(2.0)  # one frame per 0.5 s decision: real speed
    assert len(frames) == 5  # reset + 4 steps of episode 0
    assert frames[0].shape[0] >= 64 and frames[0].shape[1] >= 128  # 3 tiles of 64 px
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.1


def test_record_vector_video_keeps_every_sub_interval_frame(tmp_path):
    pytest.importorskip("moviepy")
    from usr_gym.envs import RecordVectorVideo

    venv = PathFollowingVectorEnv(
        3, render_mode="rgb_array_list", width=64, height=64, render_envs=2, **VIDEO
    )
    venv = RecordVectorVideo(venv, str(tmp_path / "v"), episode_trigger=lambda e: e == 0)
    frames, rate = record_five_vector_steps(venv, tmp_path / "v")
    assert rate == pytest.approx(20.0)
    assert len(frames) - (1 + 4 * 10) in moviepy_extra_frames()
    assert np.abs(frames[10].astype(int) - frames[5]).mean() > 0.01


def test_human_mode_shows_every_frame_off_screen(monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = PathFollowingEnv(render_mode="human", width=64, height=64, **VIDEO)
    env.reset(seed=0)
    assert env.render() is None
    env.step(env.action_space.sample())
    window = env.vector_env._window
    assert window is not None and window.frames_shown == 1 + 10
    env.close()
    assert env.vector_env._window is None


def test_human_mode_opens_a_window():
    import os

    pytest.importorskip("pygame")
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        pytest.skip("no display (DISPLAY and WAYLAND_DISPLAY unset): no window to open")
    env = PathFollowingEnv(render_mode="human", **VIDEO)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    assert env.vector_env._window.frames_shown == 11
    env.close()


def test_vector_record_video_over_make_vec_sync(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers.vector import RecordVideo

    envs = gym.make_vec(
        "usr_gym/PathFollowing-v0",
        num_envs=2,
        vectorization_mode="sync",
        render_mode="rgb_array",
        width=64,
        height=64,
        **VIDEO,
    )
    envs = RecordVideo(envs, str(tmp_path / "v"), episode_trigger=lambda e: e == 0)
    frames, rate = record_five_vector_steps(envs, tmp_path / "v")
    assert rate == pytest.approx(2.0) and len(frames) == 5
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.1
