"""Evaluate trained PPO policies against the paper's constant parameters and the other controllers.

For each run directory (written by ``training/train_ppo.py``: ``model.zip``, ``vecnormalize.pkl``,
``args.json``) or shipped policy name (``usr_gym.policies.available()``) the trained policy is
evaluated on held-out seeds under the paper's fixed-time controller, next to the paper's constant
parameters under the proposed controller, Ref1, Ref2 and PD, on the same episodes and with the same
reward weights as in training. Writes to ``--out``: ``table.md`` / ``table.csv`` (mean and 95% CI
of return, cross-track RMSE, speed along the path, head swing, events, effort), ``verdict.md`` (the
training criteria, checked), ``learning_curve.png``, ``trajectories.png`` and ``parameters.png``.

Statistics (:mod:`usr_gym.stats`, from ``scipy.stats``): each row's mean with a percentile
bootstrap 95 % CI over the episodes; the return criterion is paired: each training seed's
return minus the reference's (the best constant given with ``--constants``, else the paper's
parameters) on the same held-out episodes, with a bootstrap CI over those episodes (met when its
lower bound is above 0); across the training seeds, the interquartile mean of the paired
differences with a stratified-bootstrap CI (:func:`paired_return_gap`). Head swing is judged by
``head_osc_rms`` (the oscillation after the approach phase, docs/model.md "Metrics");
``head_swing_rms`` (the spread including the initial turn) is reported beside it.

Example::

    python training/evaluate.py runs/gait_s0 runs/gait_s1 runs/gait_s2 --episodes 32 \\
        --out results/gait
    python training/evaluate.py changing_ppo_s0 changing_ppo_s1 changing_ppo_s2 \\
        --controllers fixed_time --best-constant results/changing/best_constant_osc/best.json \\
        --fault-episodes 16 --out results/changing/eval_3seeds
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from usr_gym.evaluate import evaluate, fault_response, load_sb3_policy
from usr_gym.stats import mean_ci, paired_ci, stratified_iqm_ci

METRICS = [
    "return",
    "rmse_e_s",
    "speed_along_path",
    "head_osc_rms",
    "head_swing_rms",
    "events",
    "torque_rms",
]
UNITS = {
    "return": "-",
    "rmse_e_s": "m",
    "speed_along_path": "m/s",
    "head_osc_rms": "rad",
    "head_swing_rms": "rad",
    "events": "count",
    "torque_rms": "N·m",
}


def run_env_kwargs(run: Path) -> dict[str, Any]:
    """The env keyword arguments a run was trained with (without ``controller``)."""
    args = json.loads((run / "args.json").read_text())
    kw = dict(args["env_kwargs_resolved"])
    kw.pop("controller", None)
    return kw


class Trained:
    """A trained policy to evaluate: a run directory or a shipped policy."""

    def __init__(self, name: str, run: Path | None, kwargs: dict[str, Any]) -> None:
        self.name, self.run, self.kwargs = name, run, kwargs

    @classmethod
    def of(cls, spec: str) -> Trained:
        """A run directory if ``spec`` is one, else the shipped policy of that name."""
        path = Path(spec)
        if path.is_dir():
            return cls(path.name, path, run_env_kwargs(path))
        from usr_gym import policies

        if spec in policies.available():
            return cls(spec, None, policies.env_kwargs(spec))
        raise SystemExit(
            f"{spec} is neither a run directory nor a shipped policy ({policies.available()})"
        )

    def load(self) -> Any:
        """The policy (an object with SB3's ``predict``)."""
        if self.run is None:
            from usr_gym import policies

            return policies.load(self.name)
        return load_sb3_policy(self.run / "model.zip", self.run / "vecnormalize.pkl")


def summarise(per_episode: dict[str, np.ndarray]) -> dict[str, tuple[float, float, float]]:
    """``(mean, lo, hi)`` per metric (bootstrap 95 % CI over the episodes)."""
    return {k: mean_ci(per_episode[k]) for k in METRICS}


def ratio(a: float, b: float) -> float:
    """``a / b``, NaN when ``b`` is 0 (e.g. no progress in a very short episode)."""
    return a / b if b != 0 else float("nan")


def fmt(m: float, lo: float, hi: float) -> str:
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return f"{m:.4g}"
    return f"{m:.4g} [{lo:.4g}, {hi:.4g}]"


def paired_return_gap(
    seed_returns: list[np.ndarray], base_returns: np.ndarray
) -> tuple[list[tuple[float, float, float]], tuple[float, float, float]]:
    """The paired return comparison, per training seed and across the seeds.

    ``seed_returns[i]`` are one training seed's episode returns and ``base_returns`` a reference
    policy's returns on the *same* episodes (same reset seeds, same order). Returns, per seed,
    ``(mean, lo, hi)`` of the per-episode differences (bootstrap 95 % CI over the episodes,
    :func:`usr_gym.stats.paired_ci`), and across the seeds ``(iqm, lo, hi)`` of the
    ``(seeds, episodes)`` difference matrix (stratified bootstrap: every episode redraws its
    seeds, :func:`usr_gym.stats.stratified_iqm_ci`; NaN bounds for one seed). The episodes'
    scenario spread cancels in the differences.
    """
    base = np.asarray(base_returns, dtype=np.float64)
    rows = [np.asarray(r, dtype=np.float64) for r in seed_returns]
    per_seed = [paired_ci(r, base) for r in rows]
    across = stratified_iqm_ci(np.stack([r - base for r in rows]))
    return per_seed, across


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "runs", nargs="+", help="run directories of train_ppo.py or shipped policy names"
    )
    p.add_argument("--episodes", type=int, default=32)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--seed", type=int, default=50_000, help="held-out seeds start here")
    p.add_argument("--controllers", default="fixed_time,ref1,ref2,pd")
    p.add_argument("--out", type=Path, default=Path("results/ppo"))
    p.add_argument(
        "--constants",
        type=json.loads,
        default=None,
        help="JSON list of constant parameter sets to evaluate as extra rows (not PPO), e.g."
        ' \'[{"alpha": 0.1, "omega": 1.0}]\' (other parameters: the paper\'s); the first is the'
        " reference of the verdict (the best constant), the paper's parameters otherwise",
    )
    p.add_argument(
        "--best-constant",
        type=Path,
        default=None,
        help="best.json of training/best_constant.py: its parameters become the first constant "
        "(the verdict's reference), labelled 'best constant'",
    )
    p.add_argument(
        "--fault-episodes",
        type=int,
        default=0,
        help="also run this many held-out episodes per policy with a joint that locks and one "
        "that goes limp at --fault-time s (faults.md: speed retained, cross-track RMSE after)",
    )
    p.add_argument("--fault-time", type=float, default=30.0, help="s, failure time")
    p.add_argument(
        "--limp-damping",
        type=float,
        default=0.0,
        help="N·m·s/rad, faults.limp_damping of the limp runs (0: a free joint)",
    )
    p.add_argument(
        "--task",
        choices=["gait", "trigger"],
        default=None,
        help="which criteria to check (default: from the runs' action mode)",
    )
    a = p.parse_args(argv)
    out: Path = a.out
    out.mkdir(parents=True, exist_ok=True)
    sources = [Trained.of(r) for r in a.runs]
    kw = sources[0].kwargs
    for src in sources[1:]:
        if src.kwargs != kw:
            raise SystemExit(f"{src.name} was trained on a different task than {sources[0].name}")
    task = a.task or ("trigger" if kw["action_mode"] == "trigger" else "gait")

    rows: list[tuple[str, dict[str, tuple[float, float]], dict[str, np.ndarray]]] = []
    baseline = evaluate("paper", a.controllers.split(","), a.episodes, a.seed, a.num_envs, kw)
    for kind, res in baseline["controllers"].items():
        rows.append((f"paper parameters, {kind}", summarise(res["episodes"]), res["episodes"]))
    constants = []
    named = [("constant " + json.dumps(c, separators=(",", ":")), c) for c in a.constants or []]
    if a.best_constant is not None:
        best = json.loads(a.best_constant.read_text())["params"]
        named.insert(0, ("best constant " + json.dumps(best, separators=(",", ":")), best))
    for label, params in named:
        res = evaluate(
            dict(params),
            ["fixed_time"],
            a.episodes,
            a.seed,
            a.num_envs,
            kw,
            record_trajectory=False,
        )
        eps = res["controllers"]["fixed_time"]["episodes"]
        name = label + ", fixed_time"
        rows.append((name, summarise(eps), eps))
        constants.append((name, eps))
    trained = []
    for src in sources:
        res = evaluate(src.load(), ["fixed_time"], a.episodes, a.seed, a.num_envs, kw)
        eps = res["controllers"]["fixed_time"]["episodes"]
        rows.append((f"PPO {src.name}, fixed_time", summarise(eps), eps))
        trained.append((src, res, eps))

    # table
    header = ["policy"] + [f"{m} ({UNITS[m]})" for m in METRICS]
    with open(out / "table.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["policy"] + [x for m in METRICS for x in (f"{m}_mean", f"{m}_lo", f"{m}_hi")])
        for name, s, _ in rows:
            w.writerow([name] + [x for m in METRICS for x in s[m]])
    md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, s, _ in rows:
        md.append("| " + " | ".join([name] + [fmt(*s[m]) for m in METRICS]) + " |")
    caption = (
        f"{a.episodes} held-out episodes per row (reset seeds {a.seed}..{a.seed + a.episodes - 1}),"
        f" env kwargs {json.dumps(kw)}; mean [95% CI] (percentile bootstrap over episodes)."
    )
    (out / "table.md").write_text(caption + "\n\n" + "\n".join(md) + "\n")
    print(caption)
    print("\n".join(md))

    # verdict: against the best constant (the first --constants entry) if given, else the paper's
    ref_name, ref_eps = constants[0] if constants else (rows[0][0], rows[0][2])
    ref = summarise(ref_eps)
    lines = [f"# Verdict ({task} task), reference: {ref_name}", ""]
    all_ok = True
    for r, _, eps in trained:
        s = summarise(eps)
        pm, plo, phi = paired_ci(eps["return"], ref_eps["return"])

        def rel(m: str, s: dict = s) -> str:
            return f"{100 * (ratio(s[m][0], ref[m][0]) - 1.0):+.1f}%"

        checks = {f"paired return difference {fmt(pm, plo, phi)}, CI above 0": bool(plo > 0)}
        if task == "gait":
            speed = ratio(s["speed_along_path"][0], ref["speed_along_path"][0]) - 1.0
            checks |= {
                f"speed along path {100 * speed:+.1f}% (>= +10%)": speed >= 0.10,
                f"head oscillation no worse ({rel('head_osc_rms')})": s["head_osc_rms"][0]
                <= ref["head_osc_rms"][0],
                f"cross-track RMSE no worse ({rel('rmse_e_s')})": s["rmse_e_s"][0]
                <= ref["rmse_e_s"][0],
                f"torque RMS no worse ({rel('torque_rms')})": s["torque_rms"][0]
                <= ref["torque_rms"][0],
            }
        else:
            fewer = 1.0 - ratio(s["events"][0], ref["events"][0])
            checks |= {
                f"events -{100 * fewer:.1f}% (>= 30% fewer)": fewer >= 0.30,
                f"cross-track RMSE no worse ({rel('rmse_e_s')})": s["rmse_e_s"][0]
                <= ref["rmse_e_s"][0],
            }
        ok = all(checks.values())
        all_ok &= ok
        lines.append(f"## {r.name}: {'met' if ok else 'NOT met'}")
        lines += [f"- [{'x' if v else ' '}] {k}" for k, v in checks.items()]
        lines.append(f"- (info) head swing incl. the initial turn {rel('head_swing_rms')}")
        for oname, oeps in [(rows[0][0], rows[0][2]), *constants]:
            if oname != ref_name:
                d = paired_ci(eps["return"], oeps["return"])
                lines.append(f"- (info) paired return difference to {oname}: {fmt(*d)}")
        lines.append("")
    for cname, ceps in constants:  # not PPO: for comparison only
        c = summarise(ceps)
        base = summarise(rows[0][2])
        rels = ", ".join(
            f"{m} {100 * (ratio(c[m][0], base[m][0]) - 1.0):+.1f}%" for m in METRICS[1:]
        )
        d = paired_ci(ceps["return"], rows[0][2]["return"])
        lines.append(
            f"(info, not PPO) {cname}: {rels} relative to the paper's; paired return "
            f"difference {fmt(*d)}"
        )
    if constants:
        lines.append("")
    if trained:
        per_seed, (im, ilo, ihi) = paired_return_gap(
            [np.asarray(e["return"]) for _, _, e in trained], np.asarray(ref_eps["return"])
        )
        lines.append(
            f"Across the {len(per_seed)} training seeds, return minus {ref_name} on the same "
            f"episodes: IQM {fmt(im, ilo, ihi)} (stratified bootstrap 95% CI)"
            + ("" if len(per_seed) > 1 else " (an interval needs at least 2 training seeds)")
            + "."
        )
    lines.append(f"\nAll criteria met for every seed: {all_ok}")
    (out / "verdict.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    if a.fault_episodes > 0:
        policies = [("paper parameters", "paper"), *((n, dict(p)) for n, p in named)]
        policies += [(f"PPO {src.name}", src.load()) for src in sources]
        fl = [
            f"{a.fault_episodes} held-out episodes per row (reset seeds {a.seed}..), a joint "
            f"(drawn per episode) fails at {a.fault_time:g} s (a limp joint "
            + (f"with damping {a.limp_damping:g} N·m·s/rad" if a.limp_damping > 0 else "free")
            + "); speed before: decisions ending "
            f"in (10, {a.fault_time:g}] s; after: from the failure to the episode's end "
            "(its time limit or an earlier termination, see diverged); mean [95% CI] over "
            "episodes (percentile bootstrap); speed retained: mean after / mean before.",
            "",
            "| policy | failure | speed before (m/s) | speed after (m/s) | speed retained | "
            "cross-track RMSE after (m) | diverged |",
            "|---|---|---|---|---|---|---|",
        ]
        fkw = dict(kw)
        if a.limp_damping > 0:
            base = dict(fkw.get("config") or {})
            base["faults"] = {**base.get("faults", {}), "limp_damping": a.limp_damping}
            fkw["config"] = base
        for pname, pol in policies:
            for kind in ("lock", "limp"):
                fr = fault_response(
                    pol, kind, a.fault_episodes, a.seed, a.num_envs, fkw, fail_time=a.fault_time
                )
                before, after = np.nanmean(fr["speed_before"]), np.nanmean(fr["speed_after"])
                cells = [
                    fmt(*mean_ci(fr["speed_before"])),
                    fmt(*mean_ci(fr["speed_after"])),
                    f"{ratio(after, before):.3f}",
                    fmt(*mean_ci(fr["rmse_after"])),
                ]
                fl.append(
                    f"| {pname} | {kind} | "
                    + " | ".join(cells)
                    + f" | {np.mean(fr['diverged']):.2f} |"
                )
        (out / "faults.md").write_text("\n".join(fl) + "\n")
        print("\n".join(fl))

    plots(sources, trained, baseline, ref, kw, out)
    return 0


def plots(
    runs: list[Trained], trained: list, baseline: dict, base: dict, kw: dict, out: Path
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # learning curves from EvalCallback's evaluations.npz
    fig, ax = plt.subplots(figsize=(7, 4))
    for r in runs:
        f = r.run / "eval" / "evaluations.npz" if r.run is not None else None
        if f is not None and f.exists():
            d = np.load(f)
            ax.plot(d["timesteps"], d["results"].mean(axis=1), label=r.name)
    ax.axhline(base["return"][0], color="k", ls="--", label="reference (held-out mean)")
    ax.set_xlabel("environment steps (decisions)")
    ax.set_ylabel("evaluation return")
    ax.set_title("PPO learning curves (evaluation on separate seeds during training)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png", dpi=120)
    plt.close(fig)

    # trajectories of env 0, episode 0: paper parameters vs the first trained policy
    fig, ax = plt.subplots(figsize=(7, 6))
    tp = baseline["controllers"]["fixed_time"]["trajectory"]
    if tp is not None:
        ax.plot(tp["path_x"], tp["path_y"], color="0.6", lw=3, label="path")
        ax.plot(tp["x"], tp["y"], label="paper parameters")
    for r, res, _ in trained:
        tt = res["controllers"]["fixed_time"]["trajectory"]
        if tt is not None:
            ax.plot(tt["x"], tt["y"], label=f"PPO {r.name}")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.set_title("Centre-of-mass trajectories, held-out episode 0")
    fig.tight_layout()
    fig.savefig(out / "trajectories.png", dpi=120)
    plt.close(fig)

    # chosen parameters over one held-out episode
    import gymnasium as gym

    import usr_gym  # noqa: F401

    r0 = runs[0]
    pol = r0.load()
    env = gym.make_vec(
        "usr_gym/PathFollowing-v0", num_envs=1, vectorization_mode="vector_entry_point", **kw
    )
    obs, _ = env.reset(seed=50_000)
    names = list(env.action_names)
    hist: dict[str, list[float]] = {n: [] for n in names}
    t: list[float] = []
    for k in range(10_000):
        act, _ = pol.predict(obs, deterministic=True)
        params = env.action_to_params(np.asarray(act)[0])
        for n in names:
            hist[n].append(params[n])
        t.append(k * env.decision_interval)
        obs, _, term, trunc, _ = env.step(act)
        if term[0] or trunc[0]:
            break
    env.close()
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 1.6 * len(names) + 1), sharex=True)
    axes = np.atleast_1d(axes)
    from usr_gym.baselines import paper_params

    pp = paper_params()
    for ax, n in zip(axes, names, strict=True):
        ax.plot(t, hist[n], label=f"PPO {r0.name}")
        if n in pp:
            ax.axhline(pp[n], color="k", ls="--", lw=1, label="paper")
        ax.set_ylabel(n)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("simulated time (s)")
    fig.suptitle("Parameters chosen by the policy over one held-out episode")
    fig.tight_layout()
    fig.savefig(out / "parameters.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
