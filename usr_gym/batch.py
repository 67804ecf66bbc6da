"""K robots stepped together in Rust."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from .config import ConfigLike, config_json


class BatchSimulator:
    """K robots of one scenario, each running the full closed loop, stepped in parallel.

    Args:
        config: scenario (dict, TOML path or None for the defaults).
        num_envs: number of robots K (>= 1).
        seed: robot ``i`` draws its noise from the stream ``(seed, i)``; results are bit-identical
            for any ``num_threads`` and for robot ``i`` alone or inside any larger batch.
        num_threads: worker threads (None: all cores).

    Stepping releases the GIL. Arrays returned by :meth:`state` and :meth:`metrics` are fresh
    copies (the caller owns them); nothing is copied per step.
    """

    def __init__(
        self,
        config: ConfigLike = None,
        num_envs: int = 1,
        seed: int = 0,
        num_threads: int | None = None,
    ) -> None:
        num_envs = _as_int("num_envs", num_envs, 1, 1 << 20)
        seed = _as_int("seed", seed, 0, 2**64 - 1)
        if num_threads is not None:
            num_threads = _as_int("num_threads", num_threads, 1, 1024)
        self._sim = _core.BatchSimulator(config_json(config), num_envs, seed, num_threads)
        self.config: dict[str, Any] = json.loads(self._sim.config_json)

    def get_state(self) -> bytes:
        """The complete simulator state as bytes (configuration, per-robot parameters, dynamic
        state and random streams); :meth:`from_state` continues bit-identically from it."""
        return self._sim.get_state()

    @classmethod
    def from_state(cls, state: bytes, num_threads: int | None = None) -> BatchSimulator:
        """Rebuild a simulator from :meth:`get_state` bytes (ValueError if they are corrupt)."""
        if not isinstance(state, bytes | bytearray | memoryview):
            raise TypeError(f"state must be bytes, got {type(state).__name__}")
        if num_threads is not None:
            num_threads = _as_int("num_threads", num_threads, 1, 1024)
        self = cls.__new__(cls)
        self._sim = _core.BatchSimulator.from_state(bytes(state), num_threads)
        self.config = json.loads(self._sim.config_json)
        return self

    def __getstate__(self) -> dict[str, Any]:
        return {"state": self.get_state(), "num_threads": self.num_threads}

    def __setstate__(self, d: dict[str, Any]) -> None:
        self._sim = _core.BatchSimulator.from_state(d["state"], d["num_threads"])
        self.config = json.loads(self._sim.config_json)

    @property
    def num_envs(self) -> int:
        """Number of robots."""
        return self._sim.num_envs

    @property
    def n_joints(self) -> int:
        """Joints per robot, N - 1."""
        return self._sim.n_joints

    @property
    def dt(self) -> float:
        """Integration step, s."""
        return self._sim.dt

    @property
    def num_threads(self) -> int:
        """Worker threads."""
        return self._sim.num_threads

    def step(self, n_steps: int = 1) -> None:
        """Advance every robot by ``n_steps`` steps of ``dt`` (GIL released)."""
        self._sim.step(_as_int("n_steps", n_steps, 0, 1 << 40))

    def reset(self, mask: npt.ArrayLike | None = None, seed: int | None = None) -> None:
        """Reset the robots where ``mask`` is true (all if None) to the initial state.

        With ``seed`` their noise streams restart at ``(seed, i)``; otherwise they continue.
        """
        m = None
        if mask is not None:
            m = np.ascontiguousarray(np.asarray(mask), dtype=bool)
            if m.shape != (self.num_envs,):
                raise ValueError(f"mask must have shape ({self.num_envs},), got {m.shape}")
        if seed is not None:
            seed = _as_int("seed", seed, 0, 2**64 - 1)
        self._sim.reset(m, seed)

    def set_params(self, name: str, values: npt.ArrayLike) -> None:
        """Set ``section.key`` per robot; ``values`` is a scalar or has length ``num_envs``.

        The settable keys, their units and allowed ranges are :func:`usr_gym.param_specs`
        (sections gait, suppression, trigger, heading, current, disturbance; switches as 0 or
        1). Every value is validated before any is applied: on error nothing changes, and the
        ``ValueError`` names the key and its allowed range.
        """
        if not isinstance(name, str):
            raise TypeError(f"name must be a str, got {type(name).__name__}")
        try:
            v = np.ascontiguousarray(np.atleast_1d(np.asarray(values, dtype=np.float64)))
        except (TypeError, ValueError) as e:
            raise TypeError(f"{name}: values must be numbers ({e})") from None
        if v.ndim != 1:
            raise ValueError(f"{name}: values must be a scalar or 1-D, got shape {v.shape}")
        bad = np.flatnonzero(~np.isfinite(v))
        if len(bad):  # (names the robot; the core rejects them too)
            where = f" (robot {bad[0]})" if len(v) > 1 else ""
            raise ValueError(f"{name}: must be a finite number, got {v[bad[0]]}{where}")
        self._sim.set_params(name, v)

    def get_params(self, name: str) -> np.ndarray:
        """Current value of ``section.key`` per robot."""
        return self._sim.get_params(name)

    def clear_metrics(self) -> None:
        """Start a new metrics window for every robot."""
        self._sim.clear_metrics()

    def clear_interval_metrics(self) -> None:
        """Start a new interval window (a second metrics window; the episode window is kept)."""
        self._sim.clear_interval_metrics()

    def reconfigure(
        self,
        index: int,
        config: ConfigLike,
        seed: int | None = None,
        stream: int | None = None,
    ) -> None:
        """Give robot ``index`` a new scenario (any ``n_links``) and reset it.

        Its random streams continue unless ``seed`` restarts them at ``(seed, stream)``
        (``stream`` defaults to ``index``; pass 0 to make robot ``index`` reproduce a lone robot
        seeded with ``seed``). The config is validated first: on error nothing changes.
        """
        index = _as_int("index", index, 0, self.num_envs - 1)
        if seed is not None:
            seed = _as_int("seed", seed, 0, 2**64 - 1)
        if stream is not None:
            stream = _as_int("stream", stream, 0, 2**64 - 1)
        self._sim.reconfigure(index, config_json(config), seed, stream)

    def metrics(self, window: str = "episode") -> dict[str, np.ndarray]:
        """Per-robot metrics (see ``docs/model.md``, Metrics).

        ``window="episode"``: since the last reset or :meth:`clear_metrics`;
        ``window="interval"``: since the last :meth:`clear_interval_metrics`.
        """
        return self._sim.metrics(window)

    def state(self, curvature_horizon: float = 3.0) -> dict[str, np.ndarray]:
        """Current state of every robot, arrays with the robot on the first axis.

        Joint arrays have :attr:`n_joints` columns (robots with fewer joints are zero-padded;
        ``n_joints`` per robot is in the dict). ``kappa_ahead`` is the largest path curvature
        (1/m) within ``curvature_horizon`` metres ahead of the virtual particle.
        """
        return self._sim.state(float(curvature_horizon))

    def link_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """Link centre positions ``(x, y)``, each (num_envs, N), m; the head is the last link."""
        return self._sim.link_positions()

    def diverged_reasons(self) -> list[str | None]:
        """Why each robot diverged (None where it did not)."""
        return self._sim.diverged_reasons()

    def path_points(self, index: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Sample points (m) of robot ``index``'s desired path."""
        return self._sim.path_points(_as_int("index", index, 0, self.num_envs - 1))


def _as_int(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an int in [{lo}, {hi}], got {type(value).__name__}")
    value = int(value)
    if not lo <= value <= hi:
        raise ValueError(f"{name} must be an int in [{lo}, {hi}], got {value}")
    return value
