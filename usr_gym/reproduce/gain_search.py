"""Search for the guidance gains the paper leaves free (Eq. 25-26), on a scenario of its own.

``python -m usr_gym.reproduce.gain_search --out DIR [--quick] [--seed S] [--threads T]
[--reuse FILE]``

The paper gives no value for ``k_s``, ``k_theta`` (Eq. 26) or ``K`` (Eq. 25) and prints Eq. 25 as
``Delta = Delta_max - (Delta_max - Delta_min) tanh(K e_s^2) 2``. This module chooses those gains
by a search whose scenario, objective, space and method are fixed here, independently of the
scenario of Tables 5-7 (the default path and Table 3 case 1). docs/gain-search.md reports it.

Scenario (``search_scenarios``)
    Path: a sinusoid from the origin along +x, amplitude 0.5 m, wavelength 12 m, 40 m long
    (initial tangent 14.7 degrees, largest curvature 0.137 1/m). Three starts: Table 3 case 3
    (``(-0.5, -0.3)`` m, ``(0.1, 0.1)`` m/s, heading pi/4: it crosses the path), and two
    explicit starts at rest, ``(-0.5, 0.5)`` m heading 0 and ``(0, -0.6)`` m heading 0.4 rad.
    Noise seeds 1 and 2 (each robot's stream 0, as a lone ``simulate`` run). The paper stack:
    NTSM controller (``controller.kind = "fixed_time"``), FTESO, dynamic trigger, composite
    disturbance; everything else at the project defaults. Run length 53.745 s, the paper's
    implied run (Table 7's 53,745 time-triggered iterations at dt = 1 ms).

Objectives (``run_cost``, ``Evaluator``, ``effort_bounded``)
    Per run: ``t_settle + W rmse_e_s + P (1 - settled)``, with ``t_settle`` the settling time to
    ``|e_s| <= 0.05`` m (the metric ``settling_time``: the run length if it does not settle),
    ``rmse_e_s`` the RMS cross-track error over the run, ``W = 100`` s/m, and ``P = 53.745`` s
    for a run that ends outside the band. A diverged run costs ``C_div = 1000`` s. ``J`` (s) is
    the mean cost over the 6 runs (3 starts x 2 seeds). The search has two objectives:

    ``unconstrained``
        ``J``.
    ``effort-bounded`` (``CHOSEN_OBJECTIVE``)
        ``J_effort = J + W_E max(0, T / T_max - 1)``, with ``T`` the candidate's torque RMS
        (metric ``torque_rms``) averaged over its 6 runs, ``T_max = 1.25 T_0`` (``EFFORT_RATIO``)
        with ``T_0`` the project defaults' mean torque RMS on the same 6 runs, and
        ``W_E = 100`` s (``W_EFFORT``): 1 s per 1 % of excess.

    The chosen set comes from ``effort-bounded``: the unconstrained optimum sits at the bottom
    of the ``k_theta`` range, where Eq. 26 is nearly a sign law and the heading offset chatters
    (3.6 times the defaults' torque RMS on the search scenario, 3.8 times on the default
    scenario, where the chattering also raises the mean ``v_t`` 1.6 times), while ``J`` is flat in
    ``k_theta`` from 0.01 to 0.1 rad (docs/gain-search.md).

Space (``SPACE``; a point is a vector ``u`` in the unit cube, mapped per dimension)
    ``heading.k_s`` log-uniform in [0.1, 20] 1/m; ``heading.k_theta`` log-uniform in
    [0.01, 1] rad; ``guidance.k_delta`` (``K``) log-uniform in [1, 1e4] 1/m^2;
    ``guidance.delta_max_factor`` uniform in [2, 12]; ``guidance.delta_min_factor`` uniform in
    [0.1, 2]. For each of the three readings of Eq. 25 (``READINGS``): ``tanh`` (project default,
    ``tanh_exponent = 1``), ``tanh2`` (``tanh_exponent = 2``) and ``halved`` (``delta_halved``:
    the whole right-hand side divided by 2). ``sigma_1``, ``y_int_max`` and ``phi_0_max`` stay at
    their defaults.

Method (``search``)
    1. A scrambled Sobol design (``scipy.stats.qmc.Sobol``, seeded) of ``2^m`` points, the same
       points for every reading (64 points; ``--quick``: 4), evaluated in one batch.
    2. Per reading, Nelder-Mead (``scipy.optimize.minimize``, bounded to the unit cube, initial
       simplex of side 0.1 at the best Sobol point) for at most 50 evaluations (``--quick``: 4).
    3. Sensitivity around each reading's optimum: each coordinate moved by +-0.05 and +-0.15 in
       the unit cube (one at a time); a profile of each key over its whole range (``PROFILE``)
       with the others at the optimum; the share of Sobol points within 10 % and 25 % of the
       best objective value. Diagnostics outside the objective are reported beside it: the RMSE of
       ``e_s`` over the last 20 s, the joint RMSE and the torque RMS.
    4. Stages 1-3 run once per objective (the Sobol design's runs are shared). The chosen set:
       the lowest ``J_effort`` over all readings.
    5. The paper's look-ahead bounds (``PAPER_BOUNDS``: ``delta_max_factor = 6``,
       ``delta_min_factor = 0.8`` fixed; ``k_s``, ``k_theta``, ``K`` free, the design's first
       three coordinates): stages 1-2 per reading with the ``effort-bounded`` objective. The
       readings of Eq. 25 differ only at fixed bounds (with free factors ``halved`` is ``tanh``
       at half the factors).
    Every candidate's 6 runs are robots of one ``usr_gym.BatchSimulator`` (``reconfigure`` with
    seed and stream 0 per robot), so a whole design is one batch; the search is deterministic
    for a seed (the Sobol scrambling seed; the simulator is bit-identical for any thread count).

Afterwards, and separately from the choice:
    6. The default scenario (``usr_gym.simulate({...}, duration=53.745)``, seed 0) with each
       reading's best set (free and paper bounds), the chosen set, the unconstrained optimum and
       the project defaults.
    7. Reachability: the same space, design and Nelder-Mead, minimising the settling time on
       the default scenario itself (seed 0). This answers whether the paper's 3.2 s settling
       to 0.05 m is reachable in the space; it does not choose the gains. Beside it, the first
       entry into the band of each reading's best, and of a constant full turn toward the path
       (``heading.kind = "off"``, ``phi_0 = -phi_0_max``).

Outputs in DIR: ``gain_search.json`` (everything), ``gain_search.md`` (the summary tables),
``evaluations.csv`` (every evaluated candidate of the search). ``--reuse FILE`` takes the
``unconstrained`` optima and the reachability results from an earlier ``gain_search.json`` of the
same settings (checked: settings, design and the defaults' ``J``) instead of recomputing them;
both depend neither on the ``effort-bounded`` objective nor on the paper-bounds search.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

import usr_gym

RUN_LENGTH = 53.745
"""s, the paper's implied run: Table 7's 53,745 time-triggered iterations at dt = 1 ms."""

SETTLE_BAND = 0.05
"""m, the settling band of the objective (the project's ``metrics.settle_threshold``)."""

W_RMSE = 100.0
"""s/m, weight of the RMS cross-track error in the per-run cost."""

C_DIVERGED = 1000.0
"""s, the cost of a diverged run."""

EFFORT_RATIO = 1.25
"""Torque budget of the ``effort-bounded`` objective, as a multiple of the project defaults' mean
torque RMS on the same runs."""

W_EFFORT = 100.0
"""s, the ``effort-bounded`` penalty per unit of relative torque excess over the budget."""

OBJECTIVES = ("unconstrained", "effort-bounded")
"""The search's objectives; ``CHOSEN_OBJECTIVE`` chooses the gains."""

CHOSEN_OBJECTIVE = "effort-bounded"
"""The objective whose optimum is the chosen set (the unconstrained optimum's heading law
chatters: docs/gain-search.md)."""

PAPER_BOUNDS: dict[str, float] = {
    "guidance.delta_max_factor": 6.0,
    "guidance.delta_min_factor": 0.8,
}
"""The paper's look-ahead bounds (``Delta_max = 6 l_link``, ``Delta_min = 0.8 l_link``), held fixed
in the paper-bounds search, where the readings of Eq. 25 differ."""

TAIL = 20.0
"""s, the trailing window of the diagnostic ``tail_rmse_e_s`` (not in the objective; half the
run when the run is shorter than 40 s)."""

PROFILE = (0.0, 0.25, 0.5, 0.75, 1.0)
"""Unit-cube coordinates of the profiles: each key over its whole range, the others at the
optimum."""

PAPER_STACK: dict[str, Any] = {
    "controller.kind": "fixed_time",
    "observer.kind": "fixed_time",
    "trigger.kind": "dynamic",
    "disturbance.kind": "composite",
}
"""The paper's stack (all project defaults), stated explicitly so the scenario is fixed."""

SEARCH_PATH: dict[str, Any] = {
    "path.kind": "sinusoid",
    "path.start": [0.0, 0.0],
    "path.heading": 0.0,
    "path.amplitude": 0.5,
    "path.wavelength": 12.0,
    "path.length": 40.0,
}

SEARCH_STARTS: tuple[dict[str, Any], ...] = (
    {"initial.case": 3},
    {
        "initial.case": 0,
        "initial.px": -0.5,
        "initial.py": 0.5,
        "initial.theta": 0.0,
        "initial.vx": 0.0,
        "initial.vy": 0.0,
    },
    {
        "initial.case": 0,
        "initial.px": 0.0,
        "initial.py": -0.6,
        "initial.theta": 0.4,
        "initial.vx": 0.0,
        "initial.vy": 0.0,
    },
)

SEARCH_SEEDS: tuple[int, ...] = (1, 2)

DEFAULT_SEED = 0
"""Noise seed of the default scenario (``usr_gym.simulate``'s default)."""


@dataclass(frozen=True)
class Dim:
    """One searched key: ``lo``..``hi``, log-uniform when ``log``."""

    key: str
    lo: float
    hi: float
    log: bool

    def value(self, u: float) -> float:
        """The key's value at ``u`` in [0, 1]."""
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            return float(math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + u * (self.hi - self.lo))

    def coord(self, v: float) -> float:
        """The unit-cube coordinate of value ``v`` (inverse of :meth:`value`)."""
        if self.log:
            return (math.log(v) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (v - self.lo) / (self.hi - self.lo)


SPACE: tuple[Dim, ...] = (
    Dim("heading.k_s", 0.1, 20.0, True),
    Dim("heading.k_theta", 0.01, 1.0, True),
    Dim("guidance.k_delta", 1.0, 1e4, True),
    Dim("guidance.delta_max_factor", 2.0, 12.0, False),
    Dim("guidance.delta_min_factor", 0.1, 2.0, False),
)

READINGS: dict[str, dict[str, Any]] = {
    "tanh": {"guidance.tanh_exponent": 1.0, "guidance.delta_halved": False},
    "tanh2": {"guidance.tanh_exponent": 2.0, "guidance.delta_halved": False},
    "halved": {"guidance.tanh_exponent": 1.0, "guidance.delta_halved": True},
}
"""The readings of the printed ``tanh(K e_s^2) 2`` in Eq. 25 (docs/model.md §3.2)."""

DEFAULT_GAINS: dict[str, Any] = {
    "heading.k_s": 1.0,
    "heading.k_theta": 0.3,
    "guidance.k_delta": 200.0,
    "guidance.delta_max_factor": 6.0,
    "guidance.delta_min_factor": 0.8,
    "guidance.tanh_exponent": 1.0,
    "guidance.delta_halved": False,
}
"""The project defaults of the searched keys (config.rs), the baseline."""


@dataclass(frozen=True)
class SearchSettings:
    """Sizes of one search (full or ``--quick``)."""

    quick: bool
    seed: int
    run_length: float
    sobol_log2: int
    nm_maxfev: int
    sens_steps: tuple[float, ...]
    starts: tuple[int, ...]
    seeds: tuple[int, ...]
    threads: int | None

    @staticmethod
    def make(quick: bool, seed: int = 0, threads: int | None = None) -> SearchSettings:
        """The full search, or the ``--quick`` one (4 s runs, one start, one seed)."""
        if quick:
            return SearchSettings(True, seed, 4.0, 2, 4, (0.1,), (0,), SEARCH_SEEDS[:1], threads)
        return SearchSettings(
            False,
            seed,
            RUN_LENGTH,
            6,
            50,
            (0.05, 0.15),
            tuple(range(len(SEARCH_STARTS))),
            SEARCH_SEEDS,
            threads,
        )


def free_dims(fixed: dict[str, float] | None = None) -> list[int]:
    """Indices in ``SPACE`` of the keys not held at a value by ``fixed``."""
    return [i for i, d in enumerate(SPACE) if d.key not in (fixed or {})]


def gains_at(
    u: Sequence[float], reading: str, fixed: dict[str, float] | None = None
) -> dict[str, Any]:
    """The dotted config keys of point ``u`` of the unit cube under ``reading``; ``u`` spans the
    keys of ``SPACE`` not in ``fixed``, which take their values from ``fixed``."""
    fixed = fixed or {}
    it = iter(u)
    g: dict[str, Any] = {
        d.key: float(fixed[d.key]) if d.key in fixed else d.value(next(it)) for d in SPACE
    }
    if next(it, None) is not None:
        raise ValueError(f"point has more coordinates than the {len(SPACE) - len(fixed)} free keys")
    g.update(READINGS[reading])
    return g


def effort_bounded(j: float, torque_rms: float, limit: float) -> float:
    """s, the ``effort-bounded`` objective: ``J + W_EFFORT max(0, torque_rms / limit - 1)``."""
    return j + W_EFFORT * max(0.0, torque_rms / limit - 1.0)


def search_scenarios(st: SearchSettings) -> list[tuple[dict[str, Any], int]]:
    """The search scenario's runs: (dotted overrides, noise seed) per start and seed."""
    out = []
    for i in st.starts:
        for s in st.seeds:
            out.append(({**PAPER_STACK, **SEARCH_PATH, **SEARCH_STARTS[i]}, s))
    return out


def default_scenario() -> list[tuple[dict[str, Any], int]]:
    """The scenario of Tables 5-7: the project defaults, seed 0."""
    return [({}, DEFAULT_SEED)]


def run_cost(m: dict[str, float], diverged: bool, run_length: float) -> float:
    """Per-run cost (s): settling time + ``W_RMSE`` RMSE + ``run_length`` if not settled."""
    if diverged or not all(math.isfinite(m[k]) for k in ("settling_time", "rmse_e_s")):
        return C_DIVERGED
    return m["settling_time"] + W_RMSE * m["rmse_e_s"] + run_length * (1.0 - m["settled"])


class Evaluator:
    """Runs candidate gain sets on a list of scenario runs, batched, with a cache."""

    def __init__(
        self,
        scenarios: list[tuple[dict[str, Any], int]],
        run_length: float,
        threads: int | None,
        cost: Callable[[dict[str, float], bool, float], float] = run_cost,
    ) -> None:
        self.scenarios = scenarios
        self.run_length = run_length
        self.threads = threads
        self.cost = cost
        self.cache: dict[str, dict[str, Any]] = {}
        self.runs = 0
        self.effort_limit: float | None = None

    def set_effort_limit(self, limit: float) -> None:
        """Torque budget (N m) of ``J_effort``, the ``effort-bounded`` objective of a record."""
        self.effort_limit = limit
        for r in self.cache.values():
            r["J_effort"] = effort_bounded(r["J"], r["torque_rms"], limit)

    @staticmethod
    def _key(gains: dict[str, Any]) -> str:
        return json.dumps(gains, sort_keys=True)

    def evaluate(self, candidates: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """Objective and per-run metrics of each candidate (dotted gain keys), in order."""
        todo = [g for g in dict.fromkeys(self._key(g) for g in candidates) if g not in self.cache]
        if todo:
            configs: list[tuple[dict[str, Any], int]] = []
            for k in todo:
                g = json.loads(k)
                for over, seed in self.scenarios:
                    configs.append((usr_gym.load_config(None, **over, **g), seed))
            sim = usr_gym.BatchSimulator(
                configs[0][0], num_envs=len(configs), seed=0, num_threads=self.threads
            )
            for i, (cfg, seed) in enumerate(configs):
                sim.reconfigure(i, cfg, seed=seed, stream=0)
            dt = float(configs[0][0]["dt"])
            n_steps = round(self.run_length / dt)
            n_tail = round(min(TAIL, 0.5 * self.run_length) / dt)
            sim.step(n_steps - n_tail)
            sim.clear_interval_metrics()
            sim.step(n_tail)
            self.runs += len(configs)
            mets = sim.metrics()
            tail = sim.metrics("interval")
            div = sim.diverged_reasons()
            n = len(self.scenarios)
            for j, k in enumerate(todo):
                rows = []
                for r in range(n):
                    i = j * n + r
                    m = {name: float(v[i]) for name, v in mets.items()}
                    m["tail_rmse_e_s"] = float(tail["rmse_e_s"][i])
                    m["diverged"] = div[i] is not None
                    m["cost"] = self.cost(m, div[i] is not None, self.run_length)
                    rows.append(m)
                self.cache[k] = {
                    "J": float(np.mean([r["cost"] for r in rows])),
                    "settling_time": float(np.mean([r["settling_time"] for r in rows])),
                    "settled": float(np.mean([r["settled"] for r in rows])),
                    "rmse_e_s": float(np.mean([r["rmse_e_s"] for r in rows])),
                    "tail_rmse_e_s": float(np.mean([r["tail_rmse_e_s"] for r in rows])),
                    "torque_rms": float(np.mean([r["torque_rms"] for r in rows])),
                    "joint_rmse": float(np.mean([r["joint_rmse"] for r in rows])),
                    "mean_v_t": float(np.mean([r["mean_v_t"] for r in rows])),
                    "diverged": int(sum(r["diverged"] for r in rows)),
                    "runs": rows,
                }
                if self.effort_limit is not None:
                    c = self.cache[k]
                    c["J_effort"] = effort_bounded(c["J"], c["torque_rms"], self.effort_limit)
        return [self.cache[self._key(g)] for g in candidates]


DIAGNOSTICS = (
    "J",
    "J_effort",
    "settling_time",
    "settled",
    "rmse_e_s",
    "tail_rmse_e_s",
    "torque_rms",
    "joint_rmse",
    "mean_v_t",
    "diverged",
)
"""Per-candidate results kept in the reports (means over the candidate's runs)."""


def _nelder_mead(
    f_obj: Callable[[np.ndarray], float], u0: np.ndarray, maxfev: int
) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """Bounded Nelder-Mead of ``f_obj`` in the unit cube from ``u0``; returns the best point and
    the history."""
    from scipy.optimize import minimize

    hist: list[dict[str, Any]] = []

    def f(u: np.ndarray) -> float:
        u = np.clip(u, 0.0, 1.0)
        j = f_obj(u)
        hist.append({"u": [float(x) for x in u], "objective": j})
        return j

    d = len(u0)
    simplex = np.repeat(u0[None, :], d + 1, axis=0)
    for i in range(d):
        # step toward the interior so the simplex stays inside the cube
        simplex[i + 1, i] += 0.1 if u0[i] <= 0.5 else -0.1
    minimize(
        f,
        u0,
        method="Nelder-Mead",
        bounds=[(0.0, 1.0)] * d,
        options={"maxfev": maxfev, "initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-3},
    )
    j0 = f_obj(u0)
    best = min(hist, key=lambda h: h["objective"]) if hist else None
    u_best = np.array(best["u"]) if best is not None and best["objective"] < j0 else u0
    return u_best, hist


def _minimise(
    ev: Evaluator,
    design: np.ndarray,
    st: SearchSettings,
    log: Callable[[str], None],
    score: str = "J",
    fixed: dict[str, float] | None = None,
    detail: bool = True,
) -> dict[str, Any]:
    """Stages 1-3 of the method for every reading on evaluator ``ev``, minimising the record
    entry ``score`` (``J`` or ``J_effort``) over the keys not held by ``fixed``; ``detail``
    adds the sensitivity and the profiles."""
    free = free_dims(fixed)
    dims = [SPACE[i] for i in free]
    design = design[:, free]
    out: dict[str, Any] = {}
    for reading in READINGS:
        t0 = time.perf_counter()

        def rec(u: Sequence[float], reading: str = reading) -> dict[str, Any]:
            return ev.evaluate([gains_at(u, reading, fixed)])[0]

        res = ev.evaluate([gains_at(u, reading, fixed) for u in design])
        js = np.array([r[score] for r in res])
        i0 = int(np.argmin(js))
        u_best, hist = _nelder_mead(lambda u: rec(u)[score], design[i0].copy(), st.nm_maxfev)
        best = rec(u_best)
        jb = best[score]
        sens = []
        profile = []
        if detail:
            # sensitivity: one coordinate at a time
            for dim, d in enumerate(dims):
                for step in st.sens_steps:
                    for sgn in (-1.0, 1.0):
                        u = u_best.copy()
                        u[dim] = min(max(u[dim] + sgn * step, 0.0), 1.0)
                        if u[dim] == u_best[dim]:
                            continue
                        r = rec(u)
                        sens.append(
                            {
                                "key": d.key,
                                "du": float(u[dim] - u_best[dim]),
                                "value": d.value(u[dim]),
                                "J": r[score],
                                "rel": r[score] / jb - 1.0,
                                "torque_rms": r["torque_rms"],
                            }
                        )
            for dim, d in enumerate(dims):
                for x in PROFILE:
                    u = u_best.copy()
                    u[dim] = x
                    r = rec(u)
                    profile.append(
                        {
                            "key": d.key,
                            "value": d.value(x),
                            **{k: r[k] for k in DIAGNOSTICS if k in r},
                        }
                    )
        out[reading] = {
            "gains": gains_at(u_best, reading, fixed),
            "u": [float(x) for x in u_best],
            "objective": jb,
            **{k: best[k] for k in DIAGNOSTICS if k in best},
            "runs": best["runs"],
            "sobol_best": {"u": [float(x) for x in design[i0]], "objective": float(js[i0])},
            "sobol_objective": [float(x) for x in js],
            "sobol_within_10pct": float(np.mean(js <= 1.10 * jb)),
            "sobol_within_25pct": float(np.mean(js <= 1.25 * jb)),
            "nelder_mead": hist,
            "sensitivity": sens,
            "profile": profile,
        }
        log(
            f"  {reading}: {score} = {jb:.3f} s (Sobol best {js[i0]:.3f}), settling "
            f"{best['settling_time']:.2f} s, RMSE {best['rmse_e_s']:.4f} m, torque RMS "
            f"{best['torque_rms']:.3f} N m ({time.perf_counter() - t0:.0f} s)"
        )
    return out


def _from_previous(prev: dict[str, Any], limit: float) -> dict[str, Any]:
    """The ``unconstrained`` results of a previous output, completed with ``J_effort``,
    ``mean_v_t`` and the field names of this version."""
    old = prev["objectives"]["unconstrained"] if "objectives" in prev else prev["per_reading"]
    out = {}
    for reading, v in old.items():
        v = dict(v)
        v["objective"] = v["J"]
        v["J_effort"] = effort_bounded(v["J"], v["torque_rms"], limit)
        v["mean_v_t"] = float(np.mean([r["mean_v_t"] for r in v["runs"]]))
        if "sobol_J" in v:
            v["sobol_objective"] = v.pop("sobol_J")
            v["sobol_best"] = {"u": v["sobol_best"]["u"], "objective": v["sobol_best"]["J"]}
            v["nelder_mead"] = [{"u": h["u"], "objective": h["J"]} for h in v["nelder_mead"]]
        for x in v["profile"]:
            x["J_effort"] = effort_bounded(x["J"], x["torque_rms"], limit)
            x.setdefault("mean_v_t", float("nan"))
        out[reading] = v
    return out


def phi_0_max_default(config: dict[str, Any] | None = None) -> float:
    """rad, the default bound of Eq. 26 (Liljeback's ``N/(2(N-1)) sqrt(c_t c_n)/c_p``)."""
    r = usr_gym.load_config(config)["robot"]
    n = r["n_links"]
    c_p = (r["c_n"] - r["c_t"]) / (2.0 * r["l"])
    return n / (2.0 * (n - 1)) * math.sqrt(r["c_t"] * r["c_n"]) / c_p


def first_entry(gains: dict[str, Any], duration: float) -> float:
    """s, the first time ``|e_s| <= SETTLE_BAND`` on the default scenario (seed 0), at 5 ms
    resolution; NaN if it never enters."""
    run = usr_gym.simulate(usr_gym.load_config(None, **gains), duration, record_every=5)
    inside = np.nonzero(np.abs(run["e_s"]) <= SETTLE_BAND)[0]
    return float(run["t"][inside[0]]) if inside.size else float("nan")


def search(
    st: SearchSettings,
    log: Callable[[str], None] = print,
    previous: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run the whole method (module docstring) and return every result as plain data.

    ``previous`` (an earlier ``gain_search.json`` of the same settings and design) supplies the
    ``unconstrained`` optima and the reachability results instead of recomputing them."""
    from scipy.stats import qmc

    t0 = time.perf_counter()
    design = qmc.Sobol(d=len(SPACE), scramble=True, seed=st.seed).random_base2(st.sobol_log2)
    ev = Evaluator(search_scenarios(st), st.run_length, st.threads)
    log(f"search scenario: {len(ev.scenarios)} runs per candidate, {st.run_length:g} s")
    base = ev.evaluate([DEFAULT_GAINS])[0]
    limit = EFFORT_RATIO * base["torque_rms"]
    ev.set_effort_limit(limit)
    log(f"effort budget: {limit:.4f} N m ({EFFORT_RATIO:g} x the defaults' torque RMS)")
    if previous is not None:
        same = {k: v for k, v in previous["settings"].items() if k != "threads"}
        mine = json.loads(json.dumps({k: v for k, v in asdict(st).items() if k != "threads"}))
        if same != mine:
            raise ValueError("previous: its settings differ from this search's")
        if previous["design"] != design.tolist():
            raise ValueError("previous: its design differs from this search's")
        if previous["baseline"]["J"] != base["J"]:
            raise ValueError("previous: its baseline J differs (another simulator version)")
    objectives: dict[str, dict[str, Any]] = {}
    for name, score in (("unconstrained", "J"), ("effort-bounded", "J_effort")):
        log(f"objective {name}")
        if name == "unconstrained" and previous is not None:
            objectives[name] = _from_previous(previous, limit)
            log("  taken from the previous output")
            continue
        objectives[name] = _minimise(ev, design, st, log, score)
    per_reading = objectives[CHOSEN_OBJECTIVE]
    chosen_reading = min(per_reading, key=lambda r: per_reading[r]["objective"])
    chosen = per_reading[chosen_reading]["gains"]
    unc = objectives["unconstrained"]
    unc_reading = min(unc, key=lambda r: unc[r]["objective"])
    log(f"paper bounds {PAPER_BOUNDS}, objective {CHOSEN_OBJECTIVE}")
    paper = _minimise(ev, design, st, log, "J_effort", fixed=PAPER_BOUNDS, detail=False)
    search_runs = ev.runs

    # 5. the default scenario (Tables 5-7), after the choice
    dv = Evaluator(default_scenario(), st.run_length, st.threads)
    sets = {"defaults": DEFAULT_GAINS, "chosen": chosen, "unconstrained": unc[unc_reading]["gains"]}
    sets.update({f"best_{r}": per_reading[r]["gains"] for r in per_reading})
    sets.update({f"paper_bounds_{r}": paper[r]["gains"] for r in paper})
    on_default = {}
    for name, g in sets.items():
        r = dv.evaluate([g])[0]
        on_default[name] = {
            "gains": g,
            **{k: r[k] for k in DIAGNOSTICS if k not in ("J", "J_effort")},
        }
    log(
        "default scenario: defaults settle in "
        f"{on_default['defaults']['settling_time']:.2f} s, chosen set in "
        f"{on_default['chosen']['settling_time']:.2f} s"
    )

    # 6. reachability on the default scenario (does not choose the gains)
    def settle_cost(m: dict[str, float], diverged: bool, run_length: float) -> float:
        if diverged or not math.isfinite(m["settling_time"]):
            return C_DIVERGED
        return m["settling_time"] + run_length * (1.0 - m["settled"])

    rv = Evaluator(default_scenario(), st.run_length, st.threads, settle_cost)
    if previous is not None:
        reach, limit_probe = previous["reach"], previous["limit"]
        for v in reach.values():
            v.setdefault("mean_v_t", float(np.mean([r["mean_v_t"] for r in v["runs"]])))
        reach_runs = previous["runs"]["reach"]
        log("reachability: taken from the previous output")
    else:
        log("reachability on the default scenario (objective: settling time only)")
        reach = _minimise(rv, design, st, log)
        for r in reach.values():
            r["nelder_mead_count"] = len(r.pop("nelder_mead"))
            r["sobol_objective_count"] = len(r["sobol_objective"])
            r["sobol_settling"] = sorted(r.pop("sobol_objective"))[:10]

        # what limits it: first entry into the band, and a constant full turn toward the path
        limit_probe = {name: first_entry(v["gains"], st.run_length) for name, v in reach.items()}
        limit_probe["full_turn"] = first_entry(
            {"heading.kind": "off", "heading.phi_0": -phi_0_max_default()}, st.run_length
        )
        limit_probe["phi_0_max"] = phi_0_max_default()
        log(f"first entry into the band: {limit_probe}")
        reach_runs = rv.runs

    return {
        "settings": asdict(st),
        "scenario": {
            "paper_stack": PAPER_STACK,
            "path": SEARCH_PATH,
            "starts": [SEARCH_STARTS[i] for i in st.starts],
            "seeds": list(st.seeds),
            "run_length": st.run_length,
        },
        "objective": {
            "settle_band": SETTLE_BAND,
            "w_rmse": W_RMSE,
            "unsettled_penalty": st.run_length,
            "diverged_cost": C_DIVERGED,
            "effort_ratio": EFFORT_RATIO,
            "w_effort": W_EFFORT,
            "effort_limit": limit,
        },
        "space": [asdict(d) for d in SPACE],
        "readings": READINGS,
        "design": design.tolist(),
        "baseline": {k: v for k, v in base.items()},
        "objectives": objectives,
        "chosen_objective": CHOSEN_OBJECTIVE,
        "chosen_reading": chosen_reading,
        "chosen": chosen,
        "unconstrained_reading": unc_reading,
        "paper_bounds": {"fixed": PAPER_BOUNDS, "per_reading": paper},
        "on_default": on_default,
        "reach": reach,
        "limit": limit_probe,
        "reused": previous is not None,
        "runs": {"search": search_runs, "default": dv.runs, "reach": reach_runs},
        "wall_s": time.perf_counter() - t0,
        "evaluations": [
            {
                "gains": json.loads(k),
                **{m: v[m] for m in ("J", "J_effort", "settling_time", "rmse_e_s", "torque_rms")},
            }
            for k, v in ev.cache.items()
        ],
    }


def _fmt(g: dict[str, Any]) -> str:
    return ", ".join(
        f"{k.split('.')[1]}={v:.4g}" if isinstance(v, float) else f"{k.split('.')[1]}={v}"
        for k, v in g.items()
    )


def _row(name: str, v: dict[str, Any], j: bool = True) -> str:
    cells = [name]
    if j:
        cells += [f"{v['J']:.3f}", f"{v['J_effort']:.3f}"]
    cells += [
        f"{v['settling_time']:.3f}",
        f"{v['settled']:.2f}",
        f"{v['rmse_e_s']:.4f}",
        f"{v['tail_rmse_e_s']:.4f}",
        f"{v['joint_rmse']:.4f}",
        f"{v['torque_rms']:.3f}",
        f"{v.get('mean_v_t', float('nan')):.4f}",
    ]
    return "| " + " | ".join(cells) + " |"


_HEAD = (
    "settling to 0.05 m (s) | settled share | RMSE e_s (m) | RMSE e_s, last 20 s (m) | "
    "joint RMSE (rad) | torque RMS (N m) | mean v_t (m/s) |"
)
_J = "J (s) | J_effort (s) |"


def summary_md(res: dict[str, Any]) -> str:
    """The summary tables of a search result."""
    space = {d.key for d in SPACE}
    obj = res["objective"]
    L = [
        f"# Gain search ({'quick' if res['settings']['quick'] else 'full'}, seed "
        f"{res['settings']['seed']})",
        "",
        f"Effort budget: {obj['effort_limit']:.4f} N m ({obj['effort_ratio']:g} x the defaults' "
        f"torque RMS); `J_effort = J + {obj['w_effort']:g} s x max(0, torque RMS / budget - 1)`.",
        "",
        "## Search scenario (means over its runs)",
        "",
        f"| set | {_J} {_HEAD}",
        "|---|---|---|---|---|---|---|---|---|---|",
        _row("project defaults", res["baseline"]),
    ]
    groups = [(o, v) for o, v in res["objectives"].items()]
    groups.append(("effort-bounded, paper bounds", res["paper_bounds"]["per_reading"]))
    for o, per in groups:
        for r, v in per.items():
            L.append(_row(f"{o}: best `{r}`", v))
    L += [
        "",
        "| objective | reading | best set | Sobol best (s) | Sobol points within 10 % / 25 % |",
        "|---|---|---|---|---|",
    ]
    for o, per in groups:
        for r, v in per.items():
            L.append(
                f"| {o} | `{r}` | {_fmt({k: x for k, x in v['gains'].items() if k in space})} | "
                f"{v['sobol_best']['objective']:.3f} | {100 * v['sobol_within_10pct']:.0f} % / "
                f"{100 * v['sobol_within_25pct']:.0f} % |"
            )
    L += [
        "",
        f"Chosen (`{res['chosen_objective']}`): `{res['chosen_reading']}`: {_fmt(res['chosen'])}.",
        "",
        "## Sensitivity (objective relative to the optimum, one coordinate moved in the unit cube)",
        "",
        "| objective | reading | key | du | value | objective (s) | change | torque RMS (N m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for o, per in res["objectives"].items():
        for r, v in per.items():
            for x in v["sensitivity"]:
                tq = x.get("torque_rms", float("nan"))
                L.append(
                    f"| {o} | {r} | `{x['key']}` | {x['du']:+.2f} | {x['value']:.4g} | "
                    f"{x['J']:.3f} | {100 * x['rel']:+.1f} % | {tq:.3f} |"
                )
    L += [
        "",
        "## Profiles (each key over its range, the others at the optimum)",
        "",
        f"| objective | reading | key | value | {_J} {_HEAD}",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for o, per in res["objectives"].items():
        for r, v in per.items():
            for x in v["profile"]:
                L.append(_row(f"{o} | {r} | `{x['key']}` | {x['value']:.4g}", x))
    L += [
        "",
        "## Default scenario (Tables 5-7: project defaults, seed 0)",
        "",
        f"| set | {_HEAD}",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, v in res["on_default"].items():
        L.append(_row(name, v, j=False))
    L += [
        "",
        "## Reachability: settling time minimised on the default scenario",
        "",
        f"| reading | {_HEAD} first entry into 0.05 m (s) | gains |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r, v in res["reach"].items():
        gains = _fmt({k: x for k, x in v["gains"].items() if k in space})
        L.append(_row(r, v, j=False) + f" {res['limit'][r]:.3f} | {gains} |")
    lim = res["limit"]
    L += [
        "",
        f"Constant full turn toward the path (`heading.kind = off`, `phi_0 = "
        f"-{lim['phi_0_max']:.4f}` rad): first entry into 0.05 m at {lim['full_turn']:.3f} s.",
        "",
        f"Runs: {res['runs']}; wall time {res['wall_s']:.0f} s"
        + (
            " (the unconstrained optima and the reachability results taken from an earlier "
            "output of the same settings, `--reuse`)."
            if res.get("reused")
            else "."
        ),
        "",
    ]
    return "\n".join(L)


def write_outputs(res: dict[str, Any], out: Path) -> None:
    """Write ``gain_search.json``, ``gain_search.md`` and ``evaluations.csv`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "gain_search.json").write_text(json.dumps(res, indent=1) + "\n")
    keys = [d.key for d in SPACE] + ["guidance.tanh_exponent", "guidance.delta_halved"]
    cols = ["J", "J_effort", "settling_time", "rmse_e_s", "torque_rms"]
    with open(out / "evaluations.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([*keys, *cols])
        for e in res["evaluations"]:
            w.writerow([e["gains"][k] for k in keys] + [e[c] for c in cols])
    (out / "gain_search.md").write_text(summary_md(res))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m usr_gym.reproduce.gain_search",
        description="Search the free guidance gains (Eq. 25-26) on a scenario that is not a "
        "table's, then report them on the default scenario (docs/gain-search.md).",
    )
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--quick", action="store_true", help="4 s runs, tiny design (a smoke test)")
    p.add_argument("--seed", type=int, default=0, help="Sobol scrambling seed (default 0)")
    p.add_argument("--threads", type=int, default=None, help="simulator threads (default all)")
    p.add_argument(
        "--reuse",
        type=Path,
        default=None,
        help="an earlier gain_search.json of the same settings: take its unconstrained optima "
        "and reachability results instead of recomputing them",
    )
    a = p.parse_args(argv)
    st = SearchSettings.make(a.quick, a.seed, a.threads)
    prev = json.loads(a.reuse.read_text()) if a.reuse is not None else None
    res = search(st, log=lambda s: print(s, flush=True), previous=prev)
    write_outputs(res, a.out)
    print(f"wrote {a.out}/gain_search.json, gain_search.md, evaluations.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
