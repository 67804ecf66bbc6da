"""Evaluate a policy on the path-following task under each low-level controller.

The policy (the paper's fixed parameters, a constant parameter set, or a trained SB3 PPO model)
runs on the native vector env ``usr_gym/PathFollowing-v0`` once per controller kind -- the
paper's fixed-time controller with its fixed-time ESO (``fixed_time``) and the comparison
controllers ``ref1``, ``ref2`` and ``pd`` (with the linear ESO) -- on the same episodes: episode
``i`` is the first episode after ``reset(seed=seed + i)`` (episodes are run ``num_envs`` at a
time, the batch starting at episode ``b`` reset with ``seed=seed + b``, so env ``j`` gets
``seed + b + j``). The table gives the mean and the 95% confidence interval (percentile bootstrap
over the episodes, :func:`usr_gym.stats.mean_ci`) of the return and of the core's episode
metrics.

Command line::

    python -m usr_gym.evaluate --policy paper --episodes 64 --num-envs 16 --seed 1000 \\
        --controllers fixed_time,ref1,ref2,pd --out results/eval_paper
    python -m usr_gym.evaluate --model ppo.zip --vecnormalize vecnormalize.pkl --out results/ppo
    python -m usr_gym.evaluate --policy NAME --controllers fixed_time   # a shipped policy

``--out DIR`` writes ``summary.csv`` (one row per controller and metric), ``episodes.csv`` (one row
per episode), ``summary.md`` and ``trajectories.png`` (the path and env 0's trajectory under each
controller). Python::

    from usr_gym.evaluate import evaluate, format_table
    result = evaluate("paper", ["fixed_time", "pd"], episodes=8, seed=0, num_envs=8,
                      env_kwargs={"max_episode_time": 30.0})
    print(format_table(result))

Security: ``--vecnormalize`` files are pickles; load only files you trust.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import pickle
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .baselines import ConstantPolicy, PaperPolicy
from .stats import mean_ci

__all__ = [
    "CONTROLLERS",
    "ENV_ID",
    "METRICS",
    "SB3Policy",
    "evaluate",
    "fault_response",
    "format_table",
    "main",
    "mean_ci",
    "write_outputs",
]

ENV_ID = "usr_gym/PathFollowing-v0"

CONTROLLERS: dict[str, str] = {
    "fixed_time": "Paper (fixed-time)",
    "ref1": "Ref1",
    "ref2": "Ref2",
    "pd": "PD",
}
"""Controller kinds (the env's ``controller`` argument) and their display names."""

METRICS: dict[str, str] = {
    "return": "-",
    "rmse_e_s": "m",
    "speed_along_path": "m/s",
    "head_swing_rms": "rad",
    "head_osc_rms": "rad",
    "events": "count",
    "torque_rms": "N m",
    "length": "steps",
    "success": "fraction",
    "off_track": "fraction",
    "diverged": "fraction",
}
"""Per-episode quantities in the table and their units. ``return`` is the undiscounted sum of
rewards and ``length`` the number of env steps (decisions); ``success`` (end of an open path
reached), ``off_track`` (cross-track error beyond the env's ``max_cross_track``) and ``diverged``
are 0/1 per episode (the episode's end reason, from the env's info; an episode ending otherwise
was truncated at the time limit). The others are the core's episode-window metrics from
``info["episode_metrics"]``."""

_CORE_METRICS = (
    "rmse_e_s",
    "speed_along_path",
    "head_swing_rms",
    "head_osc_rms",
    "events",
    "torque_rms",
)
_END_FLAGS = ("success", "off_track", "diverged")

PolicyLike = str | Callable[[Any], Any] | Any


# --------------------------------------------------------------------------------------------
# policies


class SB3Policy:
    """A stable-baselines3 model (``model.predict``) with optional VecNormalize statistics.

    ``vecnormalize`` is a ``VecNormalize`` instance (or a path to its pickle written by
    ``VecNormalize.save``); observations are normalised with its running statistics (frozen, no
    update) before ``model.predict``.
    """

    def __init__(self, model: Any, vecnormalize: Any = None) -> None:
        self.model = model
        if isinstance(vecnormalize, str | Path):
            vecnormalize = load_vecnormalize(vecnormalize)
        self.vecnormalize = vecnormalize
        if vecnormalize is not None:
            vecnormalize.training = False

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        obs = observation
        if self.vecnormalize is not None and getattr(self.vecnormalize, "norm_obs", True):
            obs = self.vecnormalize.normalize_obs(obs)
        return self.model.predict(
            obs, state=state, episode_start=episode_start, deterministic=deterministic
        )


def load_vecnormalize(path: str | Path) -> Any:
    """Unpickle VecNormalize statistics saved by ``VecNormalize.save`` (no env attached)."""
    with open(path, "rb") as f:
        vn = pickle.load(f)
    if not callable(getattr(vn, "normalize_obs", None)):
        raise TypeError(f"{path} does not hold VecNormalize statistics (got {type(vn).__name__})")
    vn.training = False
    return vn


def load_sb3_policy(model_path: str | Path, vecnormalize_path: str | Path | None) -> SB3Policy:
    """Load a PPO model (``stable_baselines3.PPO.load``) and optional VecNormalize statistics."""
    from stable_baselines3 import PPO

    model = PPO.load(str(model_path), device="cpu")
    return SB3Policy(model, vecnormalize_path)


def _policy_factory(policy: PolicyLike) -> Callable[[Any], Any]:
    """Turn ``policy`` into a function ``env -> object with predict``."""
    if isinstance(policy, str):
        if policy == "paper":
            return PaperPolicy
        raise ValueError(f"unknown policy name {policy!r} (known: 'paper')")
    if isinstance(policy, Mapping):
        params = dict(policy)
        return lambda env: ConstantPolicy(env, params)
    if isinstance(policy, type) or (
        callable(policy) and not callable(getattr(policy, "predict", None))
    ):
        return policy
    if callable(getattr(policy, "predict", None)):
        return lambda env: policy
    raise TypeError(
        "policy must be 'paper', a dict of parameters, a factory env -> policy, or an object "
        f"with predict(obs, ...), got {type(policy).__name__}"
    )


def _check_action_shape(policy: Any, env: Any) -> None:
    space = getattr(policy, "action_space", None)
    if space is None:
        space = getattr(getattr(policy, "model", None), "action_space", None)
    want = env.single_action_space.shape
    if space is not None and getattr(space, "shape", None) != want:
        raise ValueError(
            f"the model's action space has shape {space.shape} but the env's is {want}: pass the "
            "env kwargs the model was trained with (e.g. --env-kwargs '{\"action_mode\": ...}')"
        )


# --------------------------------------------------------------------------------------------
# rollout


def _info_value(infos: Mapping[str, Any], key: str, i: int) -> Any:
    """Entry ``i`` of a vector-env info key (None when absent or masked out)."""
    if key not in infos:
        return None
    mask = infos.get("_" + key)
    if mask is not None and not bool(np.asarray(mask)[i]):
        return None
    v = infos[key]
    if isinstance(v, Mapping):
        return {k: _info_value(v, k, i) for k in v if not k.startswith("_")}
    return np.asarray(v)[i] if np.ndim(v) else v


def _make_env(num_envs: int, controller: str, env_kwargs: Mapping[str, Any]) -> Any:
    import gymnasium as gym

    import usr_gym  # noqa: F401  (registers the envs)

    return gym.make_vec(
        ENV_ID,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        controller=controller,
        **env_kwargs,
    )


def _sim_of(env: Any) -> Any:
    e = env
    for _ in range(8):
        sim = getattr(e, "sim", None)
        if sim is not None:
            return sim
        nxt = getattr(e, "env", None)
        if nxt is None or nxt is e:
            break
        e = nxt
    return getattr(getattr(env, "unwrapped", None), "sim", None)


def _run_batch(
    env: Any, policy: Any, seed: int, record: bool
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray] | None]:
    """First episode of every env after ``reset(seed=seed)``; env 0's trajectory if ``record``."""
    n = int(env.num_envs)
    obs, _ = env.reset(seed=seed)
    done = np.zeros(n, dtype=bool)
    ret = np.zeros(n)
    length = np.zeros(n, dtype=np.int64)
    flags: dict[str, np.ndarray] = {k: np.zeros(n) for k in _END_FLAGS}
    core: dict[str, np.ndarray] = {k: np.full(n, np.nan) for k in _CORE_METRICS}
    sim = _sim_of(env) if record else None
    traj: dict[str, list[float]] | None = None
    path: tuple[np.ndarray, np.ndarray] | None = None
    if sim is not None:
        st = sim.state()
        traj = {"x": [float(st["px"][0])], "y": [float(st["py"][0])]}
        path = sim.path_points()
    state = None
    episode_start = np.ones(n, dtype=bool)
    while not done.all():
        actions, state = policy.predict(
            obs, state=state, episode_start=episode_start, deterministic=True
        )
        obs, rew, term, trunc, infos = env.step(actions)
        rew = np.asarray(rew, dtype=np.float64)
        term, trunc = np.asarray(term, bool), np.asarray(trunc, bool)
        active = ~done
        ret[active] += rew[active]
        length[active] += 1
        if traj is not None and sim is not None and active[0]:
            st = sim.state()
            traj["x"].append(float(st["px"][0]))
            traj["y"].append(float(st["py"][0]))
        ended = (term | trunc) & active
        for i in np.flatnonzero(ended):
            for k in _END_FLAGS:
                v = _info_value(infos, k, int(i))
                flags[k][i] = float(bool(v)) if v is not None else math.nan
            em = _info_value(infos, "episode_metrics", int(i))
            if isinstance(em, Mapping):
                for k in _CORE_METRICS:
                    if em.get(k) is not None:
                        core[k][i] = float(em[k])
        done |= ended
        episode_start = term | trunc
    out = {"return": ret, "length": length.astype(np.float64), **flags, **core}
    trajectory = None
    if traj is not None and path is not None:
        trajectory = {
            "x": np.asarray(traj["x"]),
            "y": np.asarray(traj["y"]),
            "path_x": np.asarray(path[0]),
            "path_y": np.asarray(path[1]),
        }
    return out, trajectory


def evaluate(
    policy: PolicyLike = "paper",
    controllers: Sequence[str] = tuple(CONTROLLERS),
    episodes: int = 64,
    seed: int = 1000,
    num_envs: int = 16,
    env_kwargs: Mapping[str, Any] | None = None,
    record_trajectory: bool = True,
) -> dict[str, Any]:
    """Run ``episodes`` episodes of ``policy`` under each controller kind; return the results.

    Args:
        policy: ``"paper"`` (:class:`~usr_gym.baselines.PaperPolicy`), a dict of action
            parameters (:class:`~usr_gym.baselines.ConstantPolicy`), a factory ``env -> policy``
            (called for every env created), or an object with SB3's ``predict`` (used as is).
        controllers: controller kinds (keys of :data:`CONTROLLERS`).
        episodes: episodes per controller (>= 1); episode ``i`` is reset with ``seed + i``.
        seed: seed of episode 0.
        num_envs: envs stepped together (the last batch may be smaller).
        env_kwargs: further keyword arguments of the env (not ``controller``/``num_envs``).
        record_trajectory: keep env 0's trajectory (episode 0) and path per controller.

    Returns:
        ``{"controllers": {kind: {"episodes": {metric: (episodes,) array},
        "summary": {metric: {"mean", "ci_lo", "ci_hi", "ci95", "std", "n"}}, "trajectory":
        dict | None,
        "wall_time": s}}, "episodes", "seed", "num_envs", "env_kwargs", "metrics", "policy"}``.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    controllers = list(controllers)
    if not controllers:
        raise ValueError("controllers must not be empty")
    for c in controllers:
        if c not in CONTROLLERS:
            raise ValueError(f"unknown controller {c!r}; known: {list(CONTROLLERS)}")
    kwargs = dict(env_kwargs or {})
    for bad in ("controller", "num_envs"):
        if bad in kwargs:
            raise ValueError(f"env_kwargs must not contain {bad!r}")
    factory = _policy_factory(policy)
    num_envs = min(num_envs, episodes)

    results: dict[str, Any] = {}
    for kind in controllers:
        t0 = time.perf_counter()
        per: dict[str, list[np.ndarray]] = {k: [] for k in METRICS}
        trajectory = None
        envs: dict[int, Any] = {}
        try:
            for start in range(0, episodes, num_envs):
                m = min(num_envs, episodes - start)
                if m not in envs:
                    envs[m] = _make_env(m, kind, kwargs)
                env = envs[m]
                pol = factory(env)
                _check_action_shape(pol, env)
                out, traj = _run_batch(env, pol, seed + start, record_trajectory and start == 0)
                if traj is not None:
                    trajectory = traj
                for k in METRICS:
                    per[k].append(out[k])
        finally:
            for env in envs.values():
                env.close()
        eps = {k: np.concatenate(v) for k, v in per.items()}
        summary = {}
        for k, v in eps.items():
            mean, lo, hi = mean_ci(v)
            finite = v[np.isfinite(v)]
            summary[k] = {
                "mean": mean,
                "ci_lo": lo,
                "ci_hi": hi,
                # half the interval's width (the bootstrap interval need not be symmetric)
                "ci95": 0.5 * (hi - lo),
                "std": float(finite.std(ddof=1)) if len(finite) > 1 else math.nan,
                "n": len(finite),
            }
        results[kind] = {
            "episodes": eps,
            "summary": summary,
            "trajectory": trajectory,
            "wall_time": time.perf_counter() - t0,
        }
    return {
        "controllers": results,
        "episodes": episodes,
        "seed": seed,
        "num_envs": num_envs,
        "env_kwargs": kwargs,
        "metrics": dict(METRICS),
        "policy": _policy_name(policy),
    }


def fault_response(
    policy: PolicyLike,
    kind: str,
    episodes: int = 16,
    seed: int = 60_000,
    num_envs: int = 16,
    env_kwargs: Mapping[str, Any] | None = None,
    fail_time: float = 30.0,
    settle: float = 10.0,
) -> dict[str, np.ndarray]:
    """How ``policy`` copes when a joint fails mid-episode (``kind``: ``"lock"`` or ``"limp"``).

    Every episode (episode ``i`` reset with ``seed + i``, the env of ``env_kwargs`` with the
    paper's fixed-time controller) has a joint (drawn by the core) fail at ``fail_time`` s.
    Per episode, from the per-decision ``info`` values: ``speed_before`` (m/s, mean
    ``speed_along_path`` of the decisions ending in ``(settle, fail_time]``), ``speed_after``
    (the same after ``fail_time``, until the episode ends), ``speed_retained`` (their ratio),
    ``rmse_after`` (m, RMS of ``e_s`` at the decision ends after ``fail_time``), ``diverged``
    and ``off_track`` (0/1: how the episode ended). ``env_kwargs["config"]``, if given, must be
    a dict.
    """
    if kind not in ("lock", "limp"):
        raise ValueError(f"kind must be 'lock' or 'limp', got {kind!r}")
    kw = dict(env_kwargs or {})
    base = kw.get("config") or {}
    if not isinstance(base, Mapping):
        raise TypeError("fault_response: env_kwargs['config'] must be a dict")
    kw["config"] = {
        **base,
        "faults": {**base.get("faults", {}), "joint_failure": kind, "joint": -1, "time": fail_time},
    }
    kw["joint_failure"] = "config"
    factory = _policy_factory(policy)
    cols = ("speed_before", "speed_after", "speed_retained", "rmse_after", "diverged", "off_track")
    out: dict[str, list[float]] = {k: [] for k in cols}
    for start in range(0, episodes, num_envs):
        m = min(num_envs, episodes - start)
        env = _make_env(m, "fixed_time", kw)
        try:
            pol = factory(env)
            _check_action_shape(pol, env)
            obs, _ = env.reset(seed=seed + start)
            done = np.zeros(m, dtype=bool)
            before: list[list[float]] = [[] for _ in range(m)]
            after: list[list[float]] = [[] for _ in range(m)]
            e_after: list[list[float]] = [[] for _ in range(m)]
            flags = np.zeros((m, 2))
            state, starts = None, np.ones(m, dtype=bool)
            while not done.all():
                act, state = pol.predict(obs, state=state, episode_start=starts, deterministic=True)
                obs, _, term, trunc, info = env.step(act)
                term, trunc = np.asarray(term, bool), np.asarray(trunc, bool)
                for i in np.flatnonzero(~done):
                    t = float(_info_value(info, "t", int(i)))
                    v = float(_info_value(info, "speed_along_path", int(i)))
                    if settle < t <= fail_time + 1e-9:
                        before[i].append(v)
                    elif t > fail_time + 1e-9:
                        after[i].append(v)
                        e_after[i].append(float(_info_value(info, "e_s", int(i))))
                    if term[i] or trunc[i]:
                        for j, k in enumerate(("diverged", "off_track")):
                            flags[i, j] = float(bool(_info_value(info, k, int(i))))
                done |= term | trunc
                starts = term | trunc
        finally:
            env.close()
        for i in range(m):
            b = float(np.mean(before[i])) if before[i] else math.nan
            a = float(np.mean(after[i])) if after[i] else math.nan
            out["speed_before"].append(b)
            out["speed_after"].append(a)
            out["speed_retained"].append(a / b if b and math.isfinite(b) else math.nan)
            ea = np.asarray(e_after[i])
            out["rmse_after"].append(float(np.sqrt(np.mean(ea**2))) if len(ea) else math.nan)
            out["diverged"].append(flags[i, 0])
            out["off_track"].append(flags[i, 1])
    return {k: np.asarray(v) for k, v in out.items()}


def _policy_name(policy: PolicyLike) -> str:
    if isinstance(policy, str):
        return policy
    if isinstance(policy, Mapping):
        return f"constant {json.dumps(dict(policy), sort_keys=True)}"
    if isinstance(policy, type):
        return policy.__name__
    return type(policy).__name__


# --------------------------------------------------------------------------------------------
# output


def _fmt(mean: float, lo: float, hi: float) -> str:
    """``mean [lo, hi]`` (4 significant digits), or the mean alone without an interval."""
    if not math.isfinite(mean):
        return "nan"
    m = f"{mean:.4g}"
    return m if not (math.isfinite(lo) and math.isfinite(hi)) else f"{m} [{lo:.4g}, {hi:.4g}]"


def _rows(result: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    kinds = list(result["controllers"])
    header = ["metric", "unit", *[CONTROLLERS.get(k, k) for k in kinds]]
    rows = []
    for metric, unit in result["metrics"].items():
        row = [metric, unit]
        for k in kinds:
            s = result["controllers"][k]["summary"][metric]
            row.append(_fmt(s["mean"], s["ci_lo"], s["ci_hi"]))
        rows.append(row)
    return header, rows


def format_table(result: Mapping[str, Any], markdown: bool = False) -> str:
    """The summary as a table: one row per metric, one column per controller, ``mean [95% CI]``."""
    header, rows = _rows(result)
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    fmt = "  ".join(f"{{:<{w}}}" if i < 2 else f"{{:>{w}}}" for i, w in enumerate(widths))
    lines = [fmt.format(*header), "  ".join("-" * w for w in widths)]
    lines += [fmt.format(*r) for r in rows]
    return "\n".join(lines)


def _caption(result: Mapping[str, Any]) -> str:
    kw = json.dumps(result["env_kwargs"], sort_keys=True) if result["env_kwargs"] else "defaults"
    return (
        f"policy {result['policy']}, {result['episodes']} episodes per controller (reset seeds "
        f"{result['seed']}..{result['seed'] + result['episodes'] - 1}), env kwargs {kw}; "
        "mean [95% CI] (percentile bootstrap over episodes)"
    )


def write_outputs(result: Mapping[str, Any], out: str | Path) -> list[Path]:
    """Write ``summary.csv``, ``episodes.csv``, ``summary.md`` and ``trajectories.png``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    p = out / "summary.csv"
    with p.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["controller", "metric", "unit", "mean", "ci_lo", "ci_hi", "std", "n"])
        for kind, r in result["controllers"].items():
            for metric, s in r["summary"].items():
                unit = result["metrics"][metric]
                row = [s["mean"], s["ci_lo"], s["ci_hi"], s["std"], s["n"]]
                w.writerow([kind, metric, unit, *row])
    written.append(p)
    p = out / "episodes.csv"
    with p.open("w", newline="") as f:
        w = csv.writer(f)
        metrics = list(result["metrics"])
        w.writerow(["controller", "episode", "seed", *metrics])
        for kind, r in result["controllers"].items():
            for i in range(result["episodes"]):
                vals = [r["episodes"][m][i] for m in metrics]
                w.writerow([kind, i, result["seed"] + i, *vals])
    written.append(p)
    p = out / "summary.md"
    p.write_text(f"{format_table(result, markdown=True)}\n\n{_caption(result)}\n")
    written.append(p)
    if any(r["trajectory"] is not None for r in result["controllers"].values()):
        p = out / "trajectories.png"
        plot_trajectories(result, p)
        written.append(p)
    return written


def plot_trajectories(result: Mapping[str, Any], path: str | Path) -> None:
    """Path and env 0's centre-of-mass trajectory (episode 0) per controller, axes in m.

    Left: the whole path; right: zoomed on the trajectories.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), dpi=120)
    drawn_paths: list[np.ndarray] = []
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    for kind, r in result["controllers"].items():
        tr = r["trajectory"]
        if tr is None:
            continue
        new_path = not any(
            len(px) == len(tr["path_x"]) and np.allclose(px, tr["path_x"]) for px in drawn_paths
        )
        for ax in axes:
            if new_path:
                label = "desired path" if not drawn_paths else f"desired path ({kind})"
                ax.plot(tr["path_x"], tr["path_y"], color="0.3", lw=2.5, alpha=0.45, label=label)
            ax.plot(tr["x"], tr["y"], lw=1.2, label=CONTROLLERS.get(kind, kind))
            ax.plot(tr["x"][:1], tr["y"][:1], "k.", ms=4)
        if new_path:
            drawn_paths.append(tr["path_x"])
        xs.append(tr["x"])
        ys.append(tr["y"])
    if xs:
        x, y = np.concatenate(xs), np.concatenate(ys)
        cx, cy = 0.5 * (x.min() + x.max()), 0.5 * (y.min() + y.max())
        half = 0.5 * max(x.max() - x.min(), y.max() - y.min(), 2.0) * 1.15
        axes[1].set_xlim(cx - half, cx + half)
        axes[1].set_ylim(cy - half, cy + half)
    for ax, title in zip(axes, ("whole path", "zoom on the trajectories"), strict=True):
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim" if title == "whole path" else "box")
        ax.grid(True, alpha=0.3)
        ax.set_title(title, fontsize=9)
    axes[1].legend(fontsize=8)
    fig.suptitle(
        f"episode 0 (reset seed {result['seed']}): centre of mass of env 0 per controller",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# --------------------------------------------------------------------------------------------
# CLI


def _json_arg(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"invalid JSON {text!r}: {e}") from None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m usr_gym.evaluate",
        description="Evaluate a policy on usr_gym/PathFollowing-v0 under each controller kind "
        "(same reset seeds) and print mean and 95% CI of return and episode metrics.",
    )
    p.add_argument(
        "--policy",
        default="paper",
        help="paper: the paper's fixed parameters; constant: --params; model: --model; or the "
        "name of a shipped policy (usr_gym.policies.available()), evaluated on its own env "
        "(its env kwargs, updated by --env-kwargs) (default: paper, or model when --model is "
        "given)",
    )
    p.add_argument(
        "--params",
        type=_json_arg,
        default=None,
        metavar="JSON",
        help="parameters of --policy constant, e.g. '{\"alpha\": 0.1}'",
    )
    p.add_argument("--model", type=Path, help="SB3 PPO model (.zip) to evaluate")
    p.add_argument("--vecnormalize", type=Path, help="VecNormalize statistics (pickle)")
    p.add_argument("--episodes", type=int, default=64, help="episodes per controller (64)")
    p.add_argument("--num-envs", type=int, default=16, help="envs stepped together (16)")
    p.add_argument("--seed", type=int, default=1000, help="reset seed of episode 0 (1000)")
    p.add_argument(
        "--controllers",
        default=",".join(CONTROLLERS),
        help=f"comma-separated controller kinds (default {','.join(CONTROLLERS)})",
    )
    p.add_argument(
        "--env-kwargs",
        type=_json_arg,
        default={},
        metavar="JSON",
        help="env keyword arguments, e.g. '{\"max_episode_time\": 60}'",
    )
    p.add_argument("--out", type=Path, help="write CSV, Markdown and a trajectory plot here")
    a = p.parse_args(argv)

    shipped = a.policy not in ("paper", "constant", "model")
    if shipped:
        from . import policies

        if a.policy not in policies.available():
            p.error(
                f"--policy {a.policy!r}: not paper, constant, model or a shipped policy "
                f"({', '.join(policies.available()) or 'none shipped'})"
            )
        if a.model is not None or a.params is not None:
            p.error("a shipped --policy takes neither --model nor --params")
    if a.vecnormalize is not None and a.model is None:
        p.error("--vecnormalize needs --model")
    if a.model is not None and a.policy == "paper":
        a.policy = "model"
    if a.policy == "model" and a.model is None:
        p.error("--policy model needs --model PATH")
    if a.policy != "constant" and a.params is not None:
        p.error("--params is only for --policy constant")
    if not isinstance(a.env_kwargs, dict):
        p.error("--env-kwargs must be a JSON object")
    controllers = [c.strip() for c in a.controllers.split(",") if c.strip()]

    policy: PolicyLike
    if shipped:
        try:
            policy = policies.load(a.policy)
        except (ValueError, ImportError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        a.env_kwargs = {**policies.env_kwargs(a.policy), **a.env_kwargs}
    elif a.policy == "model":
        policy = load_sb3_policy(a.model, a.vecnormalize)
    elif a.policy == "constant":
        if not isinstance(a.params, dict):
            p.error("--policy constant needs --params JSON object")
        policy = a.params
    else:
        policy = "paper"

    t0 = time.perf_counter()
    try:
        result = evaluate(policy, controllers, a.episodes, a.seed, a.num_envs, a.env_kwargs)
    except (ValueError, TypeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.policy == "model":
        result["policy"] = f"PPO {a.model}"
    elif shipped:
        result["policy"] = f"shipped policy {a.policy}"
    wall = time.perf_counter() - t0
    print(format_table(result))
    print()
    print(_caption(result))
    times = ", ".join(f"{k} {r['wall_time']:.1f} s" for k, r in result["controllers"].items())
    print(f"wall time {wall:.1f} s ({times})")
    if a.out is not None:
        for path in write_outputs(result, a.out):
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
