"""Per-episode scenarios: the environment's constructor options turned into one config per episode.

Every option is either fixed or drawn at each reset from the env's own generator (seeded with
``seed + i`` for env ``i``), so a seeded run is reproducible end to end:

- ``path``: ``"random"`` (a seeded smooth random curve, a new one every episode), ``"line"``,
  ``"sinusoid"`` (amplitude U[0.5, 1.5] m with a random sign, wavelength U[8, 16] m),
  ``"circle"`` (radius U[4, 8] m, turning left or right at random), ``"waypoints"`` (the
  config's waypoint course, by default the paper-like course of straights and 45-degree turns),
  or ``"config"`` (the config's ``path`` section unchanged). A sequence draws one kind uniformly.
- ``disturbance``: ``"none" | "external" | "state" | "composite"`` (Table 2) or ``"config"``;
  a sequence draws one uniformly.
- ``current``: the largest ocean-current speed, m/s: each episode draws a speed U[0, current]
  and a direction U[0, 2 pi). ``0`` keeps the config's ``current`` section.
- ``initial``: ``"cases"`` (one of Table 3's three cases, uniformly), ``"case1"``, ``"case2"``,
  ``"case3"``, ``"random"`` (position U[-1, 1]^2 m, heading U[-pi, pi), world velocity
  U[-0.1, 0.1]^2 m/s) or ``"config"``.
- ``perturbation``: relative model-parameter spread ``p`` in [0, 0.5]: each of ``robot.m``,
  ``c_t``, ``c_n``, ``lambda_1``, ``lambda_2`` is multiplied by U[1 - p, 1 + p] (``c_t`` is kept
  below ``c_n``). The controller and observer are built from the same (perturbed) parameters:
  this is domain randomisation of the robot, not a controller/plant mismatch.
- ``n_links``: the number of links N (2..64), or a sequence to draw from.
- ``controller``: ``"fixed_time"`` (the paper's NTSM law with the fixed-time ESO), ``"ref1"``,
  ``"ref2"``, ``"pd"`` (these three with the linear ESO), or ``"config"``; or a sequence.
- ``torque_limit``: actuator saturation, N·m per joint (``controller.torque_limit``); ``0``
  keeps the config's value (0 there = no saturation); a pair ``(lo, hi)`` draws U[lo, hi].
- ``joint_failure``: ``"none"``, ``"lock"``, ``"limp"``, ``"random"`` (lock or limp, equally
  likely) or ``"config"``; or a sequence. A failing joint and its failure time are drawn by the
  core from the robot's fault stream (``faults.joint = -1``, ``faults.time = -1``: uniform in
  ``[faults.time_min, faults.time_max]``, default [5, 60] s).
- ``current_changes``: switches of the ocean current within the episode, 0..16 (needs
  ``current > 0``): ``n`` switch times U[5, 55] s (sorted, at least ``current_ramp`` apart), each
  to a new speed U[0, current] and direction U[0, 2 pi), reached by a linear ramp of
  ``current_ramp`` s (default 2 s, range [0, 10]); the core's ``current_schedule``. Drawn after
  every other option, so the scenarios of ``current_changes = 0`` are unchanged.

Named presets (``scenario=``) set several options at once; an option passed with a value other
than its default overrides the preset's:

- ``"changing"``: conditions that change within an episode, where a constant parameter set has
  to compromise: the path is the waypoint course (straights joined by 45-degree turns) or a
  random curve; the ocean current (up to 0.1 m/s) switches 3 times (``current_changes = 3``);
  a third of the episodes each run with no failure, a joint that locks and a joint that goes
  limp at a random time (``joint_failure = ("none", "lock", "limp")``); the joint torques
  saturate at 5 N·m (``torque_limit = 5``; without a limit the controller's torque on a locked
  joint grows without bound).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "CONTROLLERS",
    "CURRENT_SWITCH_WINDOW",
    "DISTURBANCES",
    "INITIAL_STATES",
    "JOINT_FAILURES",
    "PATH_KINDS",
    "PRESETS",
    "ScenarioOptions",
    "sample_scenario",
]

PATH_KINDS = ("random", "line", "sinusoid", "circle", "waypoints", "config")
DISTURBANCES = ("none", "external", "state", "composite", "config")
INITIAL_STATES = ("cases", "case1", "case2", "case3", "random", "config")
CONTROLLERS = ("fixed_time", "ref1", "ref2", "pd", "config")
JOINT_FAILURES = ("none", "lock", "limp", "random", "config")
PERTURBED = ("m", "c_t", "c_n", "lambda_1", "lambda_2")
CURRENT_SWITCH_WINDOW = (5.0, 55.0)
"""s, the interval the current's switch times are drawn from."""

PRESETS: dict[str, dict[str, Any]] = {
    "changing": {
        "path": ("waypoints", "random"),
        "current": 0.1,
        "current_changes": 3,
        "joint_failure": ("none", "lock", "limp"),
        "torque_limit": 5.0,
    },
}
"""Named scenario presets (module docs): the options each one sets."""


def _choices(name: str, value: Any, allowed: Sequence[str]) -> tuple[str, ...]:
    vals = (value,) if isinstance(value, str) else value
    try:
        vals = tuple(vals)
    except TypeError:
        raise TypeError(
            f"{name} must be one of {list(allowed)} or a sequence of them, got {value!r}"
        ) from None
    if not vals:
        raise ValueError(f"{name}: the sequence of choices is empty")
    for v in vals:
        if not isinstance(v, str) or v not in allowed:
            raise ValueError(f"{name}: {v!r} is not one of {list(allowed)}")
    return vals


def _number(name: str, value: Any, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{name} must be a number in [{lo}, {hi}], got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f"{name} must be a number in [{lo}, {hi}], got {value!r}")
    return v


@dataclass(frozen=True)
class ScenarioOptions:
    """The validated scenario options of an environment (see the module docs)."""

    path: tuple[str, ...] = ("random",)
    disturbance: tuple[str, ...] = ("composite",)
    current: float = 0.0
    initial: str = "cases"
    perturbation: float = 0.0
    n_links: tuple[int, ...] = (10,)
    controller: tuple[str, ...] = ("fixed_time",)
    torque_limit: tuple[float, float] = (0.0, 0.0)
    joint_failure: tuple[str, ...] = ("none",)
    current_changes: int = 0
    current_ramp: float = 2.0

    @classmethod
    def create(
        cls,
        *,
        path: str | Sequence[str] = "random",
        disturbance: str | Sequence[str] = "composite",
        current: float = 0.0,
        initial: str = "cases",
        perturbation: float = 0.0,
        n_links: int | Sequence[int] = 10,
        controller: str | Sequence[str] = "fixed_time",
        torque_limit: float | Sequence[float] = 0.0,
        joint_failure: str | Sequence[str] = "none",
        current_changes: int = 0,
        current_ramp: float = 2.0,
        scenario: str | None = None,
    ) -> ScenarioOptions:
        """Validate the constructor keywords (``scenario``: a preset of :data:`PRESETS`)."""
        if scenario is not None:
            if not isinstance(scenario, str) or scenario not in PRESETS:
                raise ValueError(
                    f"scenario must be None or one of {list(PRESETS)}, got {scenario!r}"
                )
            given = dict(
                path=path,
                disturbance=disturbance,
                current=current,
                initial=initial,
                perturbation=perturbation,
                n_links=n_links,
                controller=controller,
                torque_limit=torque_limit,
                joint_failure=joint_failure,
                current_changes=current_changes,
                current_ramp=current_ramp,
            )
            defaults = cls.create.__kwdefaults__
            for k, v in PRESETS[scenario].items():
                if given[k] == defaults[k]:
                    given[k] = v
            return cls.create(**given)
        if (
            isinstance(current_changes, bool)
            or not isinstance(current_changes, int | np.integer)
            or not 0 <= current_changes <= 16
        ):
            raise ValueError(f"current_changes must be an int in [0, 16], got {current_changes!r}")
        ramp = _number("current_ramp", current_ramp, 0.0, 10.0)
        if isinstance(n_links, bool):
            raise TypeError(f"n_links must be an int in [2, 64] or a sequence, got {n_links!r}")
        nl = (n_links,) if isinstance(n_links, int | np.integer) else n_links
        try:
            nl = tuple(nl)
        except TypeError:
            raise TypeError(
                f"n_links must be an int in [2, 64] or a sequence of them, got {n_links!r}"
            ) from None
        if not nl:
            raise ValueError("n_links: the sequence of choices is empty")
        for v in nl:
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or not 2 <= v <= 64:
                raise ValueError(f"n_links: every value must be an int in [2, 64], got {v!r}")
        if not isinstance(initial, str) or initial not in INITIAL_STATES:
            raise ValueError(f"initial must be one of {list(INITIAL_STATES)}, got {initial!r}")
        if isinstance(torque_limit, int | float | np.integer | np.floating) and not isinstance(
            torque_limit, bool
        ):
            tl = _number("torque_limit", torque_limit, 0.0, 1e6)
            tlr = (tl, tl)
        else:
            try:
                lo, hi = torque_limit  # type: ignore[misc]
            except (TypeError, ValueError):
                raise TypeError(
                    f"torque_limit must be a number >= 0 (N·m) or a pair (lo, hi), "
                    f"got {torque_limit!r}"
                ) from None
            tlr = (_number("torque_limit[0]", lo, 0.0, 1e6), _number("torque_limit[1]", hi, 0, 1e6))
            if tlr[0] > tlr[1]:
                raise ValueError(f"torque_limit: need lo <= hi, got {torque_limit!r}")
        return cls(
            path=_choices("path", path, PATH_KINDS),
            disturbance=_choices("disturbance", disturbance, DISTURBANCES),
            current=_number("current", current, 0.0, 2.0),
            initial=initial,
            perturbation=_number("perturbation", perturbation, 0.0, 0.5),
            n_links=tuple(int(v) for v in nl),
            controller=_choices("controller", controller, CONTROLLERS),
            torque_limit=tlr,
            joint_failure=_choices("joint_failure", joint_failure, JOINT_FAILURES),
            current_changes=int(current_changes),
            current_ramp=ramp,
        )._checked()

    def _checked(self) -> ScenarioOptions:
        if self.current_changes > 0 and self.current <= 0.0:
            raise ValueError(
                "current_changes needs current > 0 (the largest current speed, m/s), got "
                f"current = {self.current}"
            )
        return self

    @property
    def max_links(self) -> int:
        """The largest number of links any episode can have."""
        return max(self.n_links)


def _pick(rng: np.random.Generator, choices: tuple[Any, ...]) -> Any:
    return choices[0] if len(choices) == 1 else choices[int(rng.integers(len(choices)))]


def sample_scenario(
    base: dict[str, Any], opts: ScenarioOptions, rng: np.random.Generator
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One episode's config (a modified deep copy of the validated ``base``) and a summary.

    The summary (reported in the reset ``info["scenario"]``) has ``path``, ``disturbance``,
    ``initial_case`` (0 = random), ``current_x``, ``current_y`` (m/s), ``n_links``,
    ``controller``, ``torque_limit`` (N·m) and ``joint_failure``. The draws happen in a fixed
    order, so the same generator state always gives the same scenario.
    """
    cfg = copy.deepcopy(base)

    # path
    kind = _pick(rng, opts.path)
    p = cfg["path"]
    if kind == "random":
        p["kind"] = "random"
        p["seed"] = int(rng.integers(0, 2**32))
    elif kind == "sinusoid":
        p["kind"] = "sinusoid"
        p["amplitude"] = float(rng.uniform(0.5, 1.5) * (1 if rng.random() < 0.5 else -1))
        p["wavelength"] = float(rng.uniform(8.0, 16.0))
    elif kind == "circle":
        p["kind"] = "circle"
        p["radius"] = float(rng.uniform(4.0, 8.0) * (1 if rng.random() < 0.5 else -1))
    elif kind in ("line", "waypoints"):
        p["kind"] = kind
    path_kind = p["kind"]

    # disturbance
    dist = _pick(rng, opts.disturbance)
    if dist != "config":
        cfg["disturbance"]["kind"] = dist

    # ocean current
    if opts.current > 0.0:
        speed = float(rng.uniform(0.0, opts.current))
        direction = float(rng.uniform(0.0, 2.0 * math.pi))
        cfg["current"]["u_x"] = speed * math.cos(direction)
        cfg["current"]["u_y"] = speed * math.sin(direction)

    # initial state
    ini = cfg["initial"]
    if opts.initial == "cases":
        ini["case"] = int(rng.integers(1, 4))
    elif opts.initial in ("case1", "case2", "case3"):
        ini["case"] = int(opts.initial[-1])
    elif opts.initial == "random":
        ini["case"] = 0
        ini["px"], ini["py"] = (float(v) for v in rng.uniform(-1.0, 1.0, 2))
        ini["theta"] = float(rng.uniform(-math.pi, math.pi))
        ini["vx"], ini["vy"] = (float(v) for v in rng.uniform(-0.1, 0.1, 2))

    # model parameters
    if opts.perturbation > 0.0:
        r = cfg["robot"]
        f = rng.uniform(1.0 - opts.perturbation, 1.0 + opts.perturbation, len(PERTURBED))
        for k, v in zip(PERTURBED, f, strict=True):
            r[k] = float(r[k] * v)
        r["c_t"] = float(min(r["c_t"], 0.95 * r["c_n"]))

    # links
    cfg["robot"]["n_links"] = int(_pick(rng, opts.n_links))

    # controller (the reference laws run with the linear ESO, as in the paper's comparison)
    ctrl = _pick(rng, opts.controller)
    if ctrl != "config":
        cfg["controller"]["kind"] = ctrl
        cfg["observer"]["kind"] = "fixed_time" if ctrl == "fixed_time" else "linear"

    # faults
    lo, hi = opts.torque_limit
    if hi > 0.0:
        cfg["controller"]["torque_limit"] = float(lo if lo == hi else rng.uniform(lo, hi))
    fail = _pick(rng, opts.joint_failure)
    if fail == "random":
        fail = "lock" if rng.random() < 0.5 else "limp"
    if fail != "config":
        cfg["faults"]["joint_failure"] = fail
        cfg["faults"]["joint"] = -1
        cfg["faults"]["time"] = -1.0
    elif cfg["faults"]["joint"] >= cfg["robot"]["n_links"] - 1:
        raise ValueError(
            f"faults.joint = {cfg['faults']['joint']} does not exist on a robot with "
            f"{cfg['robot']['n_links']} links"
        )

    # a current that changes within the episode (last: the other draws stay as they were)
    if opts.current_changes > 0:
        lo, hi = CURRENT_SWITCH_WINDOW
        times = np.sort(rng.uniform(lo, hi, opts.current_changes))
        for k in range(1, len(times)):
            times[k] = max(times[k], times[k - 1] + opts.current_ramp + 1e-9)
        speeds = rng.uniform(0.0, opts.current, opts.current_changes)
        directions = rng.uniform(0.0, 2.0 * math.pi, opts.current_changes)
        cfg["current_schedule"] = {
            "times": [float(t) for t in times],
            "u_x": [float(v * math.cos(a)) for v, a in zip(speeds, directions, strict=True)],
            "u_y": [float(v * math.sin(a)) for v, a in zip(speeds, directions, strict=True)],
            "ramp": float(opts.current_ramp),
        }

    summary = {
        "path": str(path_kind),
        "disturbance": str(cfg["disturbance"]["kind"]),
        "initial_case": int(ini["case"]),
        "current_x": float(cfg["current"]["u_x"]),
        "current_y": float(cfg["current"]["u_y"]),
        "n_links": int(cfg["robot"]["n_links"]),
        "controller": str(cfg["controller"]["kind"]),
        "torque_limit": float(cfg["controller"]["torque_limit"]),
        "joint_failure": str(cfg["faults"]["joint_failure"]),
    }
    return cfg, summary
