"""Video recording at real speed with the frames drawn inside each decision interval.

Gymnasium's ``RecordVideo`` wrappers keep one frame per step. With ``render_mode="rgb_array"``
that is one frame per decision interval (2 per simulated second at the default 0.5 s), and the
video plays at real speed. These subclasses take the same arguments and keep *every* frame of an
``render_mode="rgb_array_list"`` env (``render_fps`` per simulated second, default 20), so the
video plays at real speed and smoothly::

    env = gym.make("usr_gym/PathFollowing-v0", render_mode="rgb_array_list")
    env = usr_gym.envs.RecordVideo(env, "videos", episode_trigger=lambda e: True)

    envs = gym.make_vec("usr_gym/PathFollowing-v0", num_envs=4, render_mode="rgb_array_list",
                        vectorization_mode="vector_entry_point", render_envs=2)
    envs = usr_gym.envs.RecordVectorVideo(envs, "videos", episode_trigger=lambda e: True)

On an ``"rgb_array"`` env they behave like gymnasium's wrappers.
"""

from __future__ import annotations

import numpy as np
from gymnasium import logger
from gymnasium.wrappers import RecordVideo as _RecordVideo
from gymnasium.wrappers.vector import RecordVideo as _RecordVectorVideo

__all__ = ["RecordVectorVideo", "RecordVideo"]


class RecordVideo(_RecordVideo):
    """``gymnasium.wrappers.RecordVideo`` keeping every frame of an ``rgb_array_list`` env."""

    def _capture_frame(self) -> None:
        assert self.recording, "Cannot capture a frame, recording wasn't started."
        frames = self.env.render()
        if isinstance(frames, list):
            self.recorded_frames += frames
        elif isinstance(frames, np.ndarray):
            self.recorded_frames.append(frames)
        else:
            self.stop_recording()
            logger.warn(f"Recording stopped: render() returned {type(frames).__name__}, not frames")


class RecordVectorVideo(_RecordVectorVideo):
    """``gymnasium.wrappers.vector.RecordVideo`` keeping every frame of an ``rgb_array_list``
    vector env (each time's frames tiled into one video frame)."""

    def _capture_frame(self) -> None:
        assert self.recording, "Cannot capture a frame, recording wasn't started."
        out = self.env.render()
        batches = out if isinstance(out, list) else [out]
        for envs_frame in batches:
            assert len(envs_frame) == self.num_envs
            if self.record_first_only:
                envs_frame = [envs_frame[0]]
            if self.frame_cols == -1 or self.frame_rows == -1:
                h, w, _ = envs_frame[0].shape
                self._get_concat_frame_shape(len(envs_frame), h, w)
            self.recorded_frames.append(self._concat_frames(envs_frame))
