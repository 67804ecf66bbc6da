"""The native vector environment: K robots stepped in one Rust call per decision."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .. import _core
from ..batch import BatchSimulator
from ..config import config_json, load_config, validate_config
from .actions import ACTION_PARAMS, PARAM_NAMES, ActionMap, check_actions
from .infos import _merge, _take, _with_mask
from .rewards import (
    CRITERIA_HEADS,
    CRITERIA_SHAPES,
    DEFAULT_CRITERIA_WEIGHTS,
    REWARD_KINDS,
    REWARD_TERMS,
    check_reference,
    check_weights,
)
from .scenario import ScenarioOptions, sample_scenario

__all__ = ["OBS_LIMIT", "PathFollowingVectorEnv", "observation_names"]

OBS_LIMIT = 1e3
_TRAIL_ROWS = 4096  # longest trail kept for rendering, steps
"""Bound of the unbounded observation elements: every element is clipped to its Box bounds."""

_SCALARS = (
    "e_s",
    "e_theta",
    "speed_along_path",
    "v_t",
    "v_n",
    "v_theta",
    "path_curvature",
    "path_curvature_ahead",
    "head_rel",
    "phi_0",
    "sin_psi",
    "cos_psi",
)


_STEP_FIELDS: tuple[str, ...] = tuple(_core.VecEnvCore.step_fields())
# the record's flag columns (diverged, off_track, success, action_clipped), consecutive
_FLAG_SLICE = slice(*_core.VecEnvCore.step_flags())
_FLAG_NAMES = _STEP_FIELDS[_FLAG_SLICE]
_METRIC_NAMES: tuple[str, ...] = tuple(_core.metric_names())
_EPISODE_COUNTS = ("events", "evaluations", "steps", "min_interval_steps")
_REFERENCE_ORDER = ("speed_along_path", "rmse_e_s", "head_swing_rms", "event_rate", "torque_rms")


def observation_names(n_max: int) -> list[str]:
    """Names of the observation elements for ``n_max`` joint slots, in order."""
    names = list(_SCALARS)
    for key in ("phi", "zhat_2", "zhat_3"):
        names += [f"{key}[{j}]" for j in range(n_max)]
    names += [f"param_{n}" for n in PARAM_NAMES]
    names.append("event_rate")
    return names


def _observation_bounds(n_max: int) -> tuple[np.ndarray, np.ndarray]:
    names = observation_names(n_max)
    low = np.full(len(names), -OBS_LIMIT, dtype=np.float32)
    high = np.full(len(names), OBS_LIMIT, dtype=np.float32)
    for i, n in enumerate(names):
        if n in ("sin_psi", "cos_psi") or n.startswith("param_"):
            low[i], high[i] = -1.0, 1.0
        elif n == "event_rate":
            low[i], high[i] = 0.0, 1.0
        elif n == "path_curvature_ahead":
            low[i] = 0.0
    return low, high


def _as_autoreset_mode(mode: Any) -> AutoresetMode:
    if isinstance(mode, AutoresetMode):
        return mode
    if isinstance(mode, str):
        for m in AutoresetMode:
            if mode in (m.value, m.name, m.name.lower()):
                return m
    names = [m.name for m in AutoresetMode]
    raise ValueError(
        f"autoreset_mode must be a gymnasium.vector.AutoresetMode {names}, got {mode!r}"
    )


def _positive(name: str, value: Any, *, allow_none: bool = False) -> float:
    if value is None and allow_none:
        return math.inf
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{name} must be a positive number, got {value!r}")
    v = float(value)
    if not (v > 0 and not math.isnan(v)):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    return v


class PathFollowingVectorEnv(VectorEnv):
    r"""Underwater snake robots following a path, K at once (``usr_gym/PathFollowing-v0``).

    ## Description

    Each sub-environment is one underwater snake robot (Table 4 of Shi, Liu and Han 2026: 10
    links, 0.28 m each) running the paper's whole control stack in Rust: integral LOS guidance
    with a variable look-ahead (Eq. 22-26), the lateral-undulation gait with head suppression
    (Eq. 2, 27, 28), the fixed-time extended state observer (Eq. 17-21), the fixed-time terminal
    sliding-mode joint controller (Eq. 29-36) and dynamic event triggering (Eq. 39-43), under
    the joint disturbances of Table 2. The agent does not command torques: between decisions it
    retunes the controller's parameters (gait, head suppression, trigger thresholds), and the
    controller runs on for one decision interval (default 0.5 s = 500 integration steps). The
    goal is to follow the path fast and accurately with a steady head (the camera) and few
    transmissions. All robots are stepped in one call into the Rust core (GIL released, one
    thread pool); the single environment :class:`PathFollowingEnv` is this class with
    ``num_envs=1``.

    ## Action Space

    ``Box(-1, 1, (A,), float32)`` per robot, where ``action_mode`` picks the parameters:
    ``"gait"`` (alpha, omega, beta), ``"suppression"`` (varsigma, kappa), ``"trigger"`` (eps,
    sigma_0, k_1) or a ``"+"``-joined combination (default ``"gait+suppression"``, A = 5), in
    the order written. Each element maps onto a physical range (the action parameters of
    :func:`usr_gym.param_specs`):

    | Name     | Config key             | Min   | Max   | Scale  | Unit   |
    |----------|------------------------|-------|-------|--------|--------|
    | alpha    | `gait.alpha`           | 0.02  | 0.15  | linear | rad    |
    | omega    | `gait.omega`           | 0.5   | 3.0   | linear | rad/s  |
    | beta     | `gait.beta`            | 0.6   | 1.6   | linear | rad    |
    | varsigma | `suppression.varsigma` | 0.1   | 5.0   | linear | -      |
    | kappa    | `suppression.kappa`    | 0     | 6     | linear | joints |
    | eps      | `trigger.eps`          | 0.05  | 5.0   | log    | -      |
    | sigma_0  | `trigger.sigma_0`      | 1e-6  | 1e-4  | log    | rad^2  |
    | k_1      | `trigger.k_1`          | 0     | 30    | linear | -      |

    Finite actions outside ``[-1, 1]`` are clipped (``info["action_clipped"]``); NaN/inf raise
    ``ValueError``. Changing parameters never makes the joint references jump: the gait phase is
    integrated (``psi' = omega``), and the core moves amplitude, phase shift and suppression
    weights towards new values with the time constant ``gait.smoothing_tau`` (config, s).
    :meth:`params_to_action` / :meth:`action_to_params` convert between the two.

    ## Observation Space

    ``Box(low, high, (21 + 3 n,), float32)``, ``n = max(n_links) - 1`` joint slots (48 for the
    default 10 links); robots with fewer joints are zero-padded. All elements are finite and
    clipped to their bounds (``±1e3`` unless stated):

    | Index          | Observation                                                     | Unit   |
    |----------------|-----------------------------------------------------------------|--------|
    | 0              | cross-track error e_s (Eq. 22), left of the path positive       | m      |
    | 1              | heading error e_theta = theta - theta_ref                       | rad    |
    | 2              | speed along the path over the last interval (0 after reset)     | m/s    |
    | 3, 4           | body velocities v_t (forward), v_n (sideways), water-relative   | m/s    |
    | 5              | heading rate v_theta                                            | rad/s  |
    | 6              | path_curvature: path curvature at the virtual particle          | 1/m    |
    | 7              | path_curvature_ahead: largest absolute curvature within 3 m     | 1/m    |
    |                | ahead (bounds [0, 1e3])                                         |        |
    | 8              | head link angle relative to the path tangent                    | rad    |
    | 9              | heading offset phi_0 of the guidance law (Eq. 26)               | rad    |
    | 10, 11         | sin, cos of the gait phase psi (bounds [-1, 1])                 | -      |
    | 12 .. 12+n-1   | joint angles phi_j (model numbering, head joint last)           | rad    |
    | 12+n .. 12+2n-1| observer joint-rate estimates zhat_2                            | rad/s  |
    | 12+2n .. 12+3n-1| observer disturbance estimates zhat_3                          | rad/s^2|
    | 12+3n .. 19+3n | commanded alpha, omega, beta, varsigma, kappa, eps, sigma_0,   | -      |
    |                | k_1, normalised to [-1, 1] like the actions (bounds [-1, 1])    |        |
    | 20+3n          | events per integration step over the last interval, [0, 1]      | -      |

    :attr:`observation_names` lists the names in order.

    ## Rewards

    Per decision interval (all terms in ``info`` as ``reward_<term>``; weights via
    ``reward_weights``): ``10 * speed_along_path - 1 * rmse(e_s) - 1 * head_swing_rms
    - 0.1 * event_rate - 0.01 * torque_rms^2`` (see :mod:`usr_gym.envs.rewards`).

    ## Starting State

    Each reset draws a scenario from the env's generator (see :mod:`usr_gym.envs.scenario`): by
    default a new smooth random path from the origin heading along +x, the composite
    disturbance, and one of Table 3's initial states (case 1: (-0.5, 0.3) m heading 0; case 2:
    (0.5, 0.3) m heading pi, i.e. facing backwards; case 3: (-0.5, -0.3) m heading pi/4), with
    the joints straight, the observer at zero, and the controller parameters of the config.

    ## Episode End

    Termination: the robot diverged (speed, joint angle or rate beyond the config's
    ``divergence`` limits; the core freezes it and flags it, never NaN), the cross-track error
    exceeded ``max_cross_track`` (default 3 m) at any time in the interval, or the end of an
    open path was reached (``info["success"]``). Truncation: simulated time reached
    ``max_episode_time`` (default 120 s, 240 decisions), or ``max_episode_steps`` decisions.

    ## Autoreset

    ``autoreset_mode=NEXT_STEP`` (default, ``metadata["autoreset_mode"]``): the step after an
    episode ends resets that env, ignores its action and returns its reset observation with
    reward 0, both flags False and its reset info. ``SAME_STEP``: a finished env is reset at
    once; ``info["final_obs"]`` (object array) and ``info["final_info"]`` hold its last
    observation and step info. ``DISABLED``: nothing is reset automatically (use
    ``reset(options={"reset_mask": mask})``). The simulated work of a NEXT_STEP reset step is
    discarded (the robots are stepped in one call), one interval per episode.

    ## Seeding

    ``reset(seed=s)`` gives env ``i`` the seed ``s + i`` (a list gives each env its own): its
    scenario generator is ``np_random(s + i)`` and its noise streams restart at ``(s + i, 0)``,
    so env ``i`` of any batch reproduces a lone env seeded ``s + i``, bit for bit. Later resets
    without a seed continue the generator and draw each episode's noise seed from it.

    ## Stepping in the core

    A step is one GIL-released call into the Rust core (``usr_core::env``), which writes into
    buffers allocated once; the results returned here are copies. :meth:`send` /
    :meth:`recv` run the step on the core's worker thread (``env_ids`` steps only those envs);
    :meth:`step_values` and :meth:`compute_reward` are the custom-reward hook. See
    ``docs/envs.md``, "The step in the core".

    ## Info

    Every step: ``reward_progress``, ``reward_cross_track``, ``reward_head``, ``reward_events``,
    ``reward_effort``, ``e_s``, ``speed_along_path``, ``head_swing_rms``, ``event_rate``,
    ``torque_rms``, ``diverged``, ``off_track``, ``success``, ``action_clipped``, ``t`` (s). At
    episode end also ``episode_metrics`` (the core's metrics over the episode: rmse_e_s,
    max_e_s, settling_time, speed_along_path, mean_v_t, head_swing_rms, head_swing_amp,
    joint_rmse, torque_rms, torque_tv, events, evaluations, steps, ...) and ``episode``
    (``r`` return, ``l`` decisions, ``t`` simulated seconds). After a reset: ``t``, ``e_s`` and
    ``scenario`` (path, disturbance, initial_case, current_x, current_y, n_links, controller,
    torque_limit, joint_failure, failed_joint). ``episode`` is off by default, so that
    gymnasium's ``RecordEpisodeStatistics`` (which refuses to overwrite the key) works;
    ``episode_stats=True`` adds it.

    ## Rendering

    ``render_mode="rgb_array"``: :meth:`render` returns one ``(height, width, 3)`` uint8 frame per
    env, the state after the last step (``metadata["render_fps"] = 1 / decision_interval``, so a
    video of one frame per step plays at real speed). ``"rgb_array_list"``: every step draws
    ``round(decision_interval * render_fps)`` frames at equally spaced times inside the interval
    (the core is stepped in as many parts; the results are the same bits), and :meth:`render`
    returns the frames drawn since the last call or reset, one tuple per time
    (``metadata["render_fps"]`` is their rate; :class:`usr_gym.envs.RecordVideo` and
    :class:`usr_gym.envs.RecordVectorVideo` write them). ``"human"``: those frames are shown in
    a pygame window as they are drawn, paced to real time. Only the first ``render_envs`` envs
    are drawn; the others get one shared black frame, so that a tuple always has ``num_envs``
    frames.

    ## Arguments

    | Parameter           | Default              | Description                                  |
    |---------------------|----------------------|----------------------------------------------|
    | `num_envs`          | 1                    | robots K                                     |
    | `config`            | None                 | base scenario: dict, TOML path or None       |
    | `action_mode`       | `"gait+suppression"` | see Action Space                             |
    | `decision_interval` | 0.5                  | s per step (rounded to whole `dt`)           |
    | `max_episode_time`  | 120.0                | s, truncation                                |
    | `max_cross_track`   | 3.0                  | m, termination (None: never)                 |
    | `reward_weights`    | None                 | dict overriding the reward weights           |
    | `reward`            | "weighted"           | "weighted" or "criteria" (see `rewards`)     |
    | `reward_reference`  | None                 | criteria reward: dict overriding references  |
    | `criteria_shape`    | "linear"             | criteria reward: "linear" or "hinge"         |
    | `criteria_head`     | "swing"              | criteria reward's head metric: "swing"       |
    |                     |                      | (head_swing_rms) or "osc" (head_osc_rms)     |
    | `path`              | `"random"`           | random, line, sinusoid, circle, waypoints,   |
    |                     |                      | config; or a sequence to draw from           |
    | `disturbance`       | `"composite"`        | none, external, state, composite, config     |
    | `current`           | 0.0                  | largest current speed, m/s (random heading)  |
    | `initial`           | `"cases"`            | cases, case1, case2, case3, random, config   |
    | `perturbation`      | 0.0                  | spread of m, c_t, c_n, lambda_1, lambda_2    |
    | `n_links`           | 10                   | links N (int or a sequence to draw from)     |
    | `controller`        | `"fixed_time"`       | fixed_time, ref1, ref2, pd, config           |
    | `torque_limit`      | 0.0                  | N·m per joint, or (lo, hi); 0: keep config   |
    | `joint_failure`     | `"none"`             | none, lock, limp, random, config             |
    | `scenario`          | None                 | a named preset of scenario options: changing |
    | `render_mode`       | None                 | rgb_array, rgb_array_list, human             |
    | `width`, `height`   | 480, 480             | frame size, pixels, in [16, 8192]            |
    | `render_fps`        | 20.0                 | frames per simulated s (list and human)      |
    | `num_threads`       | None                 | Rust worker threads (None: all cores)        |
    | `autoreset_mode`    | NEXT_STEP            | see Autoreset                                |
    | `action_ranges`     | None                 | `{name: (lo, hi)}` overriding the table      |
    | `curvature_horizon` | 3.0                  | m, look-ahead of observation 7               |
    | `max_episode_steps` | None                 | decisions, an extra truncation               |
    | `render_envs`       | None                 | render only the first envs                   |
    | `episode_stats`     | False                | report `episode` at episode end              |

    Scenario options are explained in :mod:`usr_gym.envs.scenario`.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's convention)
        "render_modes": ["rgb_array", "rgb_array_list", "human"],
        "render_fps": 2,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        config: Any = None,
        action_mode: str = "gait+suppression",
        decision_interval: float = 0.5,
        max_episode_time: float = 120.0,
        max_cross_track: float | None = 3.0,
        reward_weights: Mapping[str, float] | None = None,
        reward: str = "weighted",
        reward_reference: Mapping[str, float] | None = None,
        criteria_shape: str = "linear",
        criteria_head: str = "swing",
        path: str | Sequence[str] = "random",
        disturbance: str | Sequence[str] = "composite",
        current: float = 0.0,
        initial: str = "cases",
        perturbation: float = 0.0,
        n_links: int | Sequence[int] = 10,
        controller: str | Sequence[str] = "fixed_time",
        torque_limit: float | Sequence[float] = 0.0,
        joint_failure: str | Sequence[str] = "none",
        scenario: str | None = None,
        render_mode: str | None = None,
        num_threads: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        action_ranges: Mapping[str, Sequence[float]] | None = None,
        curvature_horizon: float = 3.0,
        max_episode_steps: int | None = None,
        render_envs: int | None = None,
        episode_stats: bool = False,
        width: int = 480,
        height: int = 480,
        render_fps: float = 20.0,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer):
            raise TypeError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if not 1 <= num_envs <= 1 << 20:
            raise ValueError(f"num_envs must be an int in [1, {1 << 20}], got {num_envs}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise TypeError(f"{name} must be an int in [16, 8192] (pixels), got {v!r}")
            if not 16 <= v <= 8192:
                raise ValueError(f"{name} must be an int in [16, 8192] (pixels), got {v}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, int | np.integer)
            or max_episode_steps < 1
        ):
            raise ValueError(
                f"max_episode_steps must be an int >= 1 or None, got {max_episode_steps!r}"
            )
        if render_envs is not None and (
            isinstance(render_envs, bool)
            or not isinstance(render_envs, int | np.integer)
            or render_envs < 1
        ):
            raise ValueError(f"render_envs must be an int >= 1 or None, got {render_envs!r}")

        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.autoreset_mode = _as_autoreset_mode(autoreset_mode)
        self.base_config: dict[str, Any] = load_config(config)
        self.scenario_options = ScenarioOptions.create(
            path=path,
            disturbance=disturbance,
            current=current,
            initial=initial,
            perturbation=perturbation,
            n_links=n_links,
            controller=controller,
            torque_limit=torque_limit,
            joint_failure=joint_failure,
            scenario=scenario,
        )
        if reward not in REWARD_KINDS:
            raise ValueError(f"reward must be one of {list(REWARD_KINDS)}, got {reward!r}")
        if criteria_shape not in CRITERIA_SHAPES:
            raise ValueError(
                f"criteria_shape must be one of {list(CRITERIA_SHAPES)}, got {criteria_shape!r}"
            )
        if criteria_head not in CRITERIA_HEADS:
            raise ValueError(
                f"criteria_head must be one of {list(CRITERIA_HEADS)}, got {criteria_head!r}"
            )
        self.reward = reward
        self.criteria_shape = criteria_shape
        self.criteria_head = criteria_head
        self.reward_weights = check_weights(
            reward_weights, DEFAULT_CRITERIA_WEIGHTS if reward == "criteria" else None
        )
        self.reward_reference = check_reference(reward_reference)
        self._amap = ActionMap(action_mode, action_ranges)
        self.action_mode = action_mode
        self.max_episode_time = _positive("max_episode_time", max_episode_time)
        self.max_cross_track = _positive("max_cross_track", max_cross_track, allow_none=True)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.curvature_horizon = float(curvature_horizon)
        if not (math.isfinite(self.curvature_horizon) and self.curvature_horizon >= 0):
            raise ValueError(f"curvature_horizon must be >= 0 (m), got {curvature_horizon!r}")
        self.render_envs = render_envs
        self.episode_stats = bool(episode_stats)
        self.width, self.height = int(width), int(height)

        self.dt = float(self.base_config["dt"])
        interval = _positive("decision_interval", decision_interval)
        self.n_inner_steps = max(1, round(interval / self.dt))
        self.decision_interval = self.n_inner_steps * self.dt
        """Actual simulated time of one step, s (``decision_interval`` rounded to whole ``dt``)."""
        fps = _positive("render_fps", render_fps)
        n_frames = min(self.n_inner_steps, max(1, round(self.decision_interval * fps)))
        # inner-step counts at which the frames of one step are drawn (the last is the step's end)
        self._frame_steps = [
            round(j * self.n_inner_steps / n_frames) for j in range(1, n_frames + 1)
        ]

        # every path kind x link count must give a valid config (errors now, not at reset)
        first = None
        for kind in self.scenario_options.path:
            for nl in self.scenario_options.n_links:
                opts = dataclasses.replace(self.scenario_options, path=(kind,), n_links=(nl,))
                cfg, _ = sample_scenario(self.base_config, opts, np.random.default_rng(0))
                cfg = validate_config(cfg)
                first = cfg if first is None else first
        self.n_max = self.scenario_options.max_links - 1
        """Joint slots in the observation (``max(n_links) - 1``)."""

        self.sim = BatchSimulator(first, self.num_envs, seed=0, num_threads=num_threads)
        """The :class:`usr_gym.BatchSimulator` running the robots."""

        low, high = _observation_bounds(self.n_max)
        self._obs_low, self._obs_high = low, high
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (self._amap.dim,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        per_step = 1 if render_mode in (None, "rgb_array") else len(self._frame_steps)
        self.metadata = {
            **type(self).metadata,
            "render_fps": per_step / self.decision_interval,
            "autoreset_mode": self.autoreset_mode,
        }

        k = self.num_envs
        self._rngs: list[np.random.Generator | None] = [None] * k
        self._configs: list[dict[str, Any]] = [first] * k
        self._scenarios: list[dict[str, Any]] = [{} for _ in range(k)]
        self._next: list[tuple[dict[str, Any], dict[str, Any]] | None] = [None] * k
        self._pending: Any = None
        amap = self._amap
        # the criteria reward's head reference is that of the constrained head metric
        head_ref = "head_osc_rms" if criteria_head == "osc" else "head_swing_rms"
        reference_order = [head_ref if m == "head_swing_rms" else m for m in _REFERENCE_ORDER]
        self._core_args = (
            [int(j) for j in amap.index],
            [(*amap.ranges[n], ACTION_PARAMS[n][3] == "log") for n in PARAM_NAMES],
            self.reward,
            [self.reward_weights[t] for t in REWARD_TERMS],
            [self.reward_reference[m] for m in reference_order],
            self.criteria_shape == "hinge",
            criteria_head == "osc",
            self.n_inner_steps,
            self.max_episode_time,
            self.max_cross_track,
            0 if self.max_episode_steps is None else self.max_episode_steps,
            self.curvature_horizon,
            self.n_max,
            self.autoreset_mode.value,
        )
        self._core = _core.VecEnvCore(self.sim._sim, *self._core_args)
        self._buf: dict[str, np.ndarray] = self._core.arrays
        self._autoreset = np.zeros(k, dtype=bool)
        # whether any entry of `_autoreset` is set (read by every step; kept with it)
        self._autoreset_any = False
        self._needs_reset = True
        # centre-of-mass trail (render mode only): one (K, 2) row per step and reset
        self._trail_buf: list[np.ndarray] = []
        self._trail_base = 0
        self._trail_start = np.zeros(k, dtype=np.int64)
        self._path_cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._last_state: dict[str, np.ndarray] | None = None
        self._frames: list[tuple[np.ndarray, ...]] = []  # rgb_array_list: frames since render()
        self._window: Any = None  # human: the pygame window

    # ------------------------------------------------------------------ public helpers
    @property
    def action_names(self) -> tuple[str, ...]:
        """The parameter names of the action elements, in order."""
        return self._amap.names

    @property
    def observation_names(self) -> list[str]:
        """The names of the observation elements, in order."""
        return observation_names(self.n_max)

    @property
    def action_map(self) -> ActionMap:
        """The :class:`~usr_gym.envs.actions.ActionMap` of this env's action mode."""
        return self._amap

    def params_to_action(self, params: Mapping[str, float]) -> np.ndarray:
        """``{name: physical value}`` of every controlled parameter -> one action (float32)."""
        return self._amap.params_to_action(params)

    def action_to_params(self, action: Any) -> dict[str, float]:
        """One action (shape ``(A,)``, clipped to [-1, 1]) -> ``{name: physical value}``."""
        return self._amap.action_to_params(action)

    def current_params(self) -> dict[str, np.ndarray]:
        """The commanded value of every action parameter per env, ``{name: (K,) array}``."""
        return {n: self._params[:, j].copy() for j, n in enumerate(PARAM_NAMES)}

    @property
    def scenarios(self) -> list[dict[str, Any]]:
        """The summary of each env's current episode scenario."""
        return [dict(s) for s in self._scenarios]

    @property
    def episode_configs(self) -> list[dict[str, Any]]:
        """The full config of each env's current episode."""
        return [json.loads(json.dumps(c)) for c in self._configs]

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all envs (or those in ``options["reset_mask"]``); see the class docs, Seeding."""
        self._idle()
        k = self.num_envs
        mask = np.ones(k, dtype=bool)
        if options is not None:
            if not isinstance(options, Mapping):
                raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
            unknown = set(options) - {"reset_mask"}
            if unknown:
                raise ValueError(
                    f"unknown reset options {sorted(unknown)}; allowed: ['reset_mask']"
                )
            if "reset_mask" in options:
                m = options["reset_mask"]
                if not isinstance(m, np.ndarray) or m.dtype != np.bool_:
                    raise TypeError("options['reset_mask'] must be a numpy bool array")
                if m.shape != (k,):
                    raise ValueError(f"options['reset_mask'] must have shape ({k},), got {m.shape}")
                if not m.any():
                    raise ValueError("options['reset_mask'] must contain at least one True value")
                mask = m.copy()
        if self._needs_reset and not mask.all():
            raise ValueError("the first reset must reset every env (no reset_mask)")
        seeds = self._seeds(seed)
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        idx = np.flatnonzero(mask)
        for i in idx:
            i = int(i)
            s = seeds[i]
            if s is not None:  # a seeded reset replaces the generator and its pre-drawn episode
                rng, _ = seeding.np_random(s)
                self._rngs[i] = rng
                self._queue(i, rng, core_seed=s % 2**64)
            elif self._next[i] is None:
                if self._rngs[i] is None:
                    self._rngs[i], _ = seeding.np_random(None)
                self._queue(i, self._rngs[i])
        self._core.reset(mask)
        self._started(idx)
        info = self._reset_info(idx)
        self._autoreset[idx] = False
        self._autoreset_any = bool(self._autoreset.any())
        self._needs_reset = False
        obs = self._buf["obs"].copy()
        if self.render_mode is not None:
            st = self.sim.state()
            self._record_trail(st, idx)
            self._last_state = st
        if self.render_mode in ("rgb_array_list", "human"):
            if mask.all():  # a full reset starts the list anew (gymnasium's rgb_array_list)
                self._frames = []
            self._emit(self._draw(self._last_state))
        return obs, _with_mask(info, mask)

    def _seeds(self, seed: Any) -> list[int | None]:
        k = self.num_envs
        if seed is None:
            return [None] * k
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            if seed < 0:
                raise ValueError(f"seed must be an int >= 0, got {seed}")
            return [int(seed) + i for i in range(k)]
        if isinstance(seed, Sequence) and not isinstance(seed, str):
            if len(seed) != k:
                raise ValueError(
                    f"a list of seeds must have num_envs = {k} entries, got {len(seed)}"
                )
            out: list[int | None] = []
            for s in seed:
                if s is not None and (
                    isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0
                ):
                    raise ValueError(f"seeds must be ints >= 0 or None, got {s!r}")
                out.append(None if s is None else int(s))
            return out
        raise TypeError(f"seed must be an int >= 0, a list of them, or None, got {seed!r}")

    def _queue(self, i: int, rng: np.random.Generator, core_seed: int | None = None) -> None:
        """Draw env ``i``'s next episode from ``rng`` (its scenario, then its noise seed unless
        given) and hand it to the core, which starts it at the env's next reset."""
        cfg, summary = sample_scenario(self.base_config, self.scenario_options, rng)
        if core_seed is None:
            core_seed = int(rng.integers(0, 2**63))
        self._core.queue(i, config_json(cfg), core_seed)
        self._next[i] = (cfg, summary)

    def _started(self, idx: np.ndarray) -> None:
        """Envs ``idx`` started their queued episode: record it, and queue the next one."""
        for i in idx:
            i = int(i)
            nxt = self._next[i]
            assert nxt is not None
            self._configs[i], self._scenarios[i] = nxt
            self._next[i] = None
            if self.autoreset_mode != AutoresetMode.DISABLED:
                self._queue(i, self._rngs[i])

    def _reset_info(self, idx: np.ndarray) -> dict[str, Any]:
        """The reset info of envs ``idx`` (full-length arrays, meaningful at ``idx``)."""
        k = self.num_envs
        ri = self._buf["reset_info"]
        scen: dict[str, np.ndarray] = {}
        for key, example in (self._scenarios[int(idx[0])] if len(idx) else {}).items():
            if isinstance(example, str):
                arr = np.full(k, "", dtype=object)
            elif isinstance(example, int):
                arr = np.zeros(k, dtype=np.int64)
            else:
                arr = np.zeros(k)
            for i in idx:
                arr[i] = self._scenarios[int(i)][key]
            scen[key] = arr
        failing = np.array(
            [self._configs[i]["faults"]["joint_failure"] != "none" for i in range(k)]
        )
        scen["failed_joint"] = np.where(failing, ri[:, 2].astype(np.int64), -1)
        return {"t": ri[:, 0].copy(), "e_s": ri[:, 1].copy(), "scenario": scen}

    # ------------------------------------------------------------------ step
    def _actions(self, actions: Any) -> np.ndarray:
        """Checked actions as a float64 or float32 ``(K, A)`` array, not yet clipped (the core
        widens float32 exactly, clips the actions and flags the clipped rows; it rejects NaN
        and inf with ``ValueError``)."""
        k, dim = self.num_envs, self._amap.dim
        if isinstance(actions, np.ndarray) and actions.shape == (k, dim):
            if actions.dtype.char in "fd" and actions.dtype.isnative:  # float32, float64
                return actions
            if actions.dtype.kind == "f":
                return np.ascontiguousarray(actions, dtype=np.float64)
        check_actions(actions, k, dim)  # raises for every bad input
        return np.ascontiguousarray(np.asarray(actions), dtype=np.float64).reshape(k, dim)

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Advance every env by one decision interval; see the class docs."""
        self._idle()
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        a = self._actions(actions)
        if self.render_mode in ("rgb_array_list", "human"):
            return self._step_drawn(a)
        any_done, any_reset = self._core.step(a)
        return self._results(any_done, any_reset)

    def _step_drawn(
        self, a: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """A step in parts, drawing the sub-interval frames (stepping n then m steps gives the
        bits of stepping n + m)."""
        resetting = self._resetting()
        self._core.step_begin(a)
        sub_frames: list[tuple[np.ndarray, ...]] = []
        done_steps = 0
        for n in self._frame_steps[:-1]:
            self._core.step_advance(n - done_steps)
            done_steps = n
            sub_frames.append(self._draw(self.sim.state(), skip=resetting))
        self._core.step_advance(self.n_inner_steps - done_steps)
        out = self._results(*self._core.step_finish())
        last = self._draw(self._last_state)
        for f in sub_frames:
            # envs reset at the start of this step show their reset frame throughout
            self._emit(tuple(last[i] if resetting[i] else f[i] for i in range(self.num_envs)))
        self._emit(last)
        return out

    def _resetting(self) -> np.ndarray:
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            return self._autoreset.copy()
        return np.zeros(self.num_envs, dtype=bool)

    def step_values(self) -> dict[str, np.ndarray]:
        """The last step's per-env record (fresh arrays): the reward terms ``reward_<term>``,
        ``e_s``, ``speed_along_path``, ``head_swing_rms``, ``event_rate``, ``torque_rms``,
        ``diverged``, ``off_track``, ``success``, ``action_clipped`` and ``t``; the input of a
        custom reward (see :meth:`compute_reward`)."""
        cols = self._buf["record"].T.copy()  # one fresh array; each value is a row of it
        out = dict(zip(_STEP_FIELDS, cols, strict=True))
        out.update(zip(_FLAG_NAMES, cols[_FLAG_SLICE] != 0.0, strict=True))
        return out

    def compute_reward(self, values: Mapping[str, np.ndarray], reward: np.ndarray) -> np.ndarray:
        """The reward returned by :meth:`step`: ``reward`` (the built-in one) by default.

        Override in a subclass for a custom reward: ``values`` is :meth:`step_values` of the
        step (arrays of shape ``(K,)``); envs that a NEXT_STEP autoreset restarted in the step
        get reward 0 whatever this returns."""
        return reward

    def _results(
        self, any_done: bool, any_reset: bool, active: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Gymnasium's step result from the core's buffers (copies: the buffers are reused);
        ``active``: the envs stepped (None: all)."""
        b = self._buf
        k = self.num_envs
        if (
            not (any_done or any_reset)
            and active is None
            and self.render_mode is None
            and type(self).compute_reward is PathFollowingVectorEnv.compute_reward
            and not self._autoreset_any
        ):
            # no episode ended, none was reset: every env is live, the info is the record
            # (the same keys, values and masks as `_with_mask(self.step_values(), all true)`,
            # built in the core)
            return self._core.live_results()
        resetting = self._resetting()
        if active is not None:
            resetting &= active
        live = ~resetting
        obs = b["obs"].copy()
        terminated = b["terminated"].copy()
        truncated = b["truncated"].copy()
        step_values = self.step_values()
        reward = b["reward"].copy()
        if type(self).compute_reward is not PathFollowingVectorEnv.compute_reward:
            reward = np.asarray(self.compute_reward(step_values, reward), dtype=np.float64)
            if reward.shape != (k,):
                raise ValueError(f"compute_reward must return shape ({k},), got {reward.shape}")
            reward = np.where(resetting, 0.0, reward)
        done = terminated | truncated
        if any_reset:
            idx = np.flatnonzero(b["reset"])
            self._started(idx)
        else:
            idx = np.empty(0, dtype=np.intp)
        if self.render_mode is not None:
            st = self.sim.state(self.curvature_horizon)
            self._record_trail(st)
            if any_reset:
                self._record_trail(st, idx)
            self._last_state = st

        end_values: dict[str, Any] = {}
        if any_done:
            ep = b["episode"]
            em: dict[str, np.ndarray] = {}
            for j, name in enumerate(_METRIC_NAMES):
                em[name] = ep[:, j].copy()
            n = len(_METRIC_NAMES)
            for j, name in enumerate(_EPISODE_COUNTS):
                em[name] = ep[:, n + j].astype(np.uint64)
            end_values["episode_metrics"] = em
            if self.episode_stats:
                end_values["episode"] = {
                    "r": ep[:, -3].copy(),
                    "l": ep[:, -2].astype(np.int64),
                    "t": ep[:, -1].copy(),
                }

        if self.autoreset_mode == AutoresetMode.SAME_STEP and any_done:
            final = _merge(_with_mask(step_values, done), _with_mask(end_values, done))
            final_obs = np.full(k, None, dtype=object)
            fo = b["final_obs"]
            for i in np.flatnonzero(done):
                final_obs[i] = fo[i].copy()
            reset_info = self._reset_info(idx)
            infos = _merge(_with_mask(step_values, ~done), _with_mask(reset_info, done))
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final, done.copy()
        else:
            infos = _with_mask(step_values, live)
            if end_values:
                infos = _merge(infos, _with_mask(end_values, done))
            if resetting.any():
                infos = _merge(infos, _with_mask(self._reset_info(idx), resetting))
            if self.autoreset_mode == AutoresetMode.NEXT_STEP:
                if active is None:
                    self._autoreset = done
                else:
                    self._autoreset[active] = done[active]
                self._autoreset_any = bool(self._autoreset.any())
        return obs, reward, terminated, truncated, infos

    # ------------------------------------------------------------------ asynchronous steps
    def send(self, actions: Any, env_ids: Any = None) -> None:
        """Start a step on the core's worker thread and return at once (EnvPool-style).

        ``env_ids`` (None: every env) selects the envs stepped, with ``actions`` of shape
        ``(len(env_ids), A)`` in that order; the other envs keep their state. The actions are
        checked here (bad ones raise ``TypeError``/``ValueError`` and nothing changes);
        :meth:`recv` waits for the step. One send may be outstanding; until its :meth:`recv`,
        every other call on the env raises ``RuntimeError``."""
        self._idle()
        if self._needs_reset:
            raise RuntimeError("call reset() before send()")
        k, dim = self.num_envs, self._amap.dim
        ids = None
        if env_ids is not None:
            ids = np.asarray(env_ids)
            if (
                ids.ndim != 1
                or ids.dtype.kind not in "iu"
                or len(ids) == 0
                or len(np.unique(ids)) != len(ids)
                or ids.min() < 0
                or ids.max() >= k
            ):
                raise ValueError(
                    f"env_ids must be distinct env indices in [0, {k}), got {env_ids!r}"
                )
            ids = ids.astype(np.int64)
            if self.render_mode in ("rgb_array_list", "human") and len(ids) != k:
                raise ValueError("env_ids must select every env in rgb_array_list/human modes")
        n = k if ids is None else len(ids)
        check_actions(actions, n, dim)  # raises for every bad input
        a = np.ascontiguousarray(np.asarray(actions), dtype=np.float64).reshape(n, dim)
        if ids is not None:
            full = np.zeros((k, dim))
            full[ids] = a
            a = full
        if self.render_mode in ("rgb_array_list", "human"):
            out = self._step_drawn(a)  # drawn steps run synchronously
            self._pending = ("done", out, ids)
            return
        if ids is None:
            self._core.send(a)
            self._pending = ("sent", None, None)
        else:
            mask = np.zeros(k, dtype=bool)
            mask[ids] = True
            self._core.send(a, mask)
            self._pending = ("sent", mask, ids)

    def recv(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """The result of the step started by :meth:`send` (waits for it): what :meth:`step`
        returns, for the envs of ``env_ids`` in their order (rows ``i`` is ``env_ids[i]``; the
        info then has ``env_id``)."""
        pending, self._pending = self._pending, None
        if pending is None:
            raise RuntimeError("recv() without a pending send()")
        kind, extra, ids = pending
        if kind == "done":
            out = extra
        else:
            any_done, any_reset = self._core.recv()
            out = self._results(any_done, any_reset, active=extra)
        if ids is None:
            return out
        obs, reward, terminated, truncated, infos = out
        infos = _take(infos, ids)
        infos["env_id"], infos["_env_id"] = ids.copy(), np.ones(len(ids), dtype=bool)
        return obs[ids], reward[ids], terminated[ids], truncated[ids], infos

    def _idle(self) -> None:
        if getattr(self, "_pending", None) is not None:
            raise RuntimeError("a send() is outstanding: call recv() first")

    @property
    def _params(self) -> np.ndarray:
        """The commanded parameters, ``(K, 8)`` (a view of the core's buffer)."""
        return self._buf["params"]

    @property
    def _open(self) -> np.ndarray:
        """Whether each env's path is open (its end is a success)."""
        return np.array([c["path"]["kind"] != "circle" for c in self._configs])

    @property
    def _speed(self) -> np.ndarray:
        return self._buf["obs"][:, 2].astype(np.float64)

    @property
    def _event_rate(self) -> np.ndarray:
        return self._buf["obs"][:, -1].astype(np.float64)

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict[str, Any]:
        self._idle()
        d = {k: v for k, v in self.__dict__.items() if k not in ("_core", "_buf", "_window")}
        d["_core_state"] = self._core.get_state()
        return d

    def __setstate__(self, d: dict[str, Any]) -> None:
        core_state = d.pop("_core_state")
        self.__dict__.update(d)
        self._window = None
        self._core = _core.VecEnvCore(self.sim._sim, *self._core_args)
        self._buf = self._core.arrays
        self._core.set_state(core_state)

    # ------------------------------------------------------------------ render
    def render(self) -> tuple[np.ndarray, ...] | list[tuple[np.ndarray, ...]] | None:
        """The frames of the render mode (see the class docs, Rendering), or None without one.

        ``"rgb_array"``: a tuple of ``num_envs`` ``(height, width, 3)`` uint8 frames (drawn for the
        first ``render_envs``, one shared black frame for the others). ``"rgb_array_list"``: the
        list of such tuples drawn since the last call or reset. ``"human"``: None (the window is
        drawn while stepping). Each frame shows the path, the robot's links (from its link
        angles), the head's view cone and the centre-of-mass trail of the episode."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' to the env"
            )
            return None
        if self._needs_reset:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "rgb_array_list":
            out, self._frames = self._frames, []
            return out
        if self.render_mode == "human":
            return None
        st = self._last_state if self._last_state is not None else self.sim.state()
        return self._draw(st)

    def _draw(
        self, st: Mapping[str, np.ndarray], skip: np.ndarray | None = None
    ) -> tuple[np.ndarray, ...]:
        """One frame per env of state ``st`` (the current simulator state); envs beyond
        ``render_envs`` and those in ``skip`` get the shared black frame."""
        from .render import render_frame

        lx, ly = self.sim.link_positions()
        n = self.num_envs if self.render_envs is None else min(self.render_envs, self.num_envs)
        blank = self._blank_frame()
        frames = []
        for i in range(n):
            if skip is not None and skip[i]:
                frames.append(blank)
                continue
            nl = int(st["n_joints"][i]) + 1
            phi = st["phi"][i, : nl - 1]
            # theta_links: theta_j - theta_(j+1) = phi_j, mean theta (the model's link angles)
            rel = np.concatenate([[0.0], -np.cumsum(phi)])
            ang = float(st["theta"][i]) + rel - rel.mean()
            px, py = self._path_points(i)
            first = max(int(self._trail_start[i]) - self._trail_base, 0)
            trail = np.array([row[i] for row in self._trail_buf[first:]]).reshape(-1, 2)
            trail = np.vstack([trail, [[st["px"][i], st["py"][i]]]])
            text = [
                f"t {st['t'][i]:6.1f} s",
                f"e_s {st['e_s'][i]:+.3f} m",
                f"v {self._speed[i]:.3f} m/s",
                f"events {self._event_rate[i]:.3f}/step",
            ]
            frames.append(
                render_frame(
                    path_x=px,
                    path_y=py,
                    link_x=lx[i, :nl],
                    link_y=ly[i, :nl],
                    head_angle=float(ang[-1]),
                    link_angles=ang,
                    link_half_length=float(self._configs[i]["robot"]["l"]),
                    trail_x=trail[:, 0] if len(trail) > 1 else None,
                    trail_y=trail[:, 1] if len(trail) > 1 else None,
                    text=text,
                    width=self.width,
                    height=self.height,
                )
            )
        frames += [blank] * (self.num_envs - n)
        return tuple(frames)

    def _blank_frame(self) -> np.ndarray:
        blank = getattr(self, "_blank", None)
        if blank is None:
            blank = np.zeros((self.height, self.width, 3), dtype=np.uint8)
            blank.flags.writeable = False
            self._blank = blank
        return blank

    def _emit(self, frames: tuple[np.ndarray, ...]) -> None:
        """Keep a tuple of frames (``rgb_array_list``) or show it (``human``)."""
        if self.render_mode == "rgb_array_list":
            self._frames.append(frames)
        elif self.render_mode == "human":
            from .human import HumanWindow

            if self._window is None:
                self._window = HumanWindow(self.metadata["render_fps"])
            n = self.num_envs if self.render_envs is None else min(self.render_envs, self.num_envs)
            self._window.show(frames[:n])

    def _record_trail(self, st: Mapping[str, np.ndarray], reset: np.ndarray | None = None) -> None:
        """Append every robot's position (render mode only); ``reset`` envs start a new trail."""
        if self.render_mode is None:
            return
        self._trail_buf.append(np.stack([st["px"], st["py"]], axis=1))
        if reset is not None:
            self._trail_start[reset] = self._trail_base + len(self._trail_buf) - 1
        if len(self._trail_buf) > _TRAIL_ROWS:
            drop = len(self._trail_buf) - _TRAIL_ROWS
            del self._trail_buf[:drop]
            self._trail_base += drop

    def _path_points(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Sample points of env ``i``'s path (the core's ``path_points`` only reports robot 0's,
        so each distinct path is sampled once by a throwaway one-robot simulator)."""
        key = json.dumps(self._configs[i]["path"], sort_keys=True)
        pts = self._path_cache.get(key)
        if pts is None:
            if len(self._path_cache) >= 64:
                self._path_cache.clear()
            pts = BatchSimulator({"path": self._configs[i]["path"]}, 1).path_points()
            self._path_cache[key] = pts
        return pts

    def close_extras(self, **kwargs: Any) -> None:
        """Drop the render caches (the simulator is freed with the env)."""
        if hasattr(self, "_path_cache"):
            self._path_cache.clear()
            self._trail_buf.clear()
            self._frames = []
        if getattr(self, "_window", None) is not None:
            self._window.close()
            self._window = None
