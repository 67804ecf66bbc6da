"""Evaluate trained PPO policies against the paper's constant parameters and the other controllers.

For each run directory (written by ``training/train_ppo.py``: ``model.zip``, ``vecnormalize.pkl``,
``args.json``) the trained policy is evaluated on held-out seeds under the paper's fixed-time
controller, next to the paper's constant parameters under the proposed controller, Ref1, Ref2
and PD, on the same episodes and with the same reward weights as in training. Writes to
``--out``: ``table.md`` / ``table.csv`` (mean and 95% CI of return, cross-track RMSE, speed along
the path, head swing, events, effort), ``verdict.md`` (the training criteria, checked),
``learning_curve.png``, ``trajectories.png`` and ``parameters.png``.

The return criterion is checked two ways in ``verdict.md``: unpaired (each seed's return CI over
episodes above the paper's, and the CI over seeds of the seed means above the paper's CI over
episodes; both are dominated by the spread between scenarios) and paired (each seed's mean
return minus the paper's on the same held-out episodes, with a 95 % Student-t CI over the
training seeds, :func:`paired_return_gap`; met when its lower bound is above 0).

Example::

    python training/evaluate.py runs/gait_s0 runs/gait_s1 runs/gait_s2 --episodes 32 \\
        --out results/gait
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from usr_gym.evaluate import evaluate, load_sb3_policy, mean_ci

METRICS = ["return", "rmse_e_s", "speed_along_path", "head_swing_rms", "events", "torque_rms"]
UNITS = {
    "return": "-",
    "rmse_e_s": "m",
    "speed_along_path": "m/s",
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


def summarise(per_episode: dict[str, np.ndarray]) -> dict[str, tuple[float, float]]:
    return {k: mean_ci(per_episode[k]) for k in METRICS}


def ratio(a: float, b: float) -> float:
    """``a / b``, NaN when ``b`` is 0 (e.g. no progress in a very short episode)."""
    return a / b if b != 0 else float("nan")


def fmt(m: float, h: float) -> str:
    return f"{m:.4g} ± {h:.2g}"


def paired_return_gap(
    seed_returns: list[np.ndarray], base_returns: np.ndarray
) -> tuple[list[float], float, float]:
    """The paired return comparison over training seeds.

    ``seed_returns[i]`` are one training seed's episode returns and ``base_returns`` the paper
    parameters' returns on the *same* episodes (same reset seeds, same order). Returns the
    per-seed mean differences ``d_i = mean(seed_returns[i] - base_returns)`` and the mean and
    95 % Student-t half-width over the seeds of ``d_i`` (``t_{0.975, n-1} s / sqrt(n)``; NaN
    half-width for one seed). The episodes' scenario spread cancels in ``d_i``, so what is left
    is the spread between training seeds, the quantity the "3 training seeds" criterion is about.
    """
    base = np.asarray(base_returns, dtype=np.float64)
    diffs = [float(np.mean(np.asarray(r, dtype=np.float64) - base)) for r in seed_returns]
    m, h = mean_ci(np.asarray(diffs))
    return diffs, m, h


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="run directories of train_ppo.py")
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
        ' \'[{"alpha": 0.1, "omega": 1.0}]\' (other parameters: the paper\'s); the verdict'
        " then also gives each PPO run's paired return difference to them",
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
    kw = run_env_kwargs(a.runs[0])
    for r in a.runs[1:]:
        if run_env_kwargs(r) != kw:
            raise SystemExit(f"{r} was trained on a different task than {a.runs[0]}")
    task = a.task or ("trigger" if kw["action_mode"] == "trigger" else "gait")

    rows: list[tuple[str, dict[str, tuple[float, float]], dict[str, np.ndarray]]] = []
    baseline = evaluate("paper", a.controllers.split(","), a.episodes, a.seed, a.num_envs, kw)
    for kind, res in baseline["controllers"].items():
        rows.append((f"paper parameters, {kind}", summarise(res["episodes"]), res["episodes"]))
    constants = []
    for params in a.constants or []:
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
        name = "constant " + json.dumps(params, separators=(",", ":")) + ", fixed_time"
        rows.append((name, summarise(eps), eps))
        constants.append((name, eps))
    trained = []
    for r in a.runs:
        pol = load_sb3_policy(r / "model.zip", r / "vecnormalize.pkl")
        res = evaluate(pol, ["fixed_time"], a.episodes, a.seed, a.num_envs, kw)
        eps = res["controllers"]["fixed_time"]["episodes"]
        rows.append((f"PPO {r.name}, fixed_time", summarise(eps), eps))
        trained.append((r, res, eps))

    # table
    header = ["policy"] + [f"{m} ({UNITS[m]})" for m in METRICS]
    with open(out / "table.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["policy"] + [x for m in METRICS for x in (f"{m}_mean", f"{m}_ci95")])
        for name, s, _ in rows:
            w.writerow([name] + [x for m in METRICS for x in s[m]])
    md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, s, _ in rows:
        md.append("| " + " | ".join([name] + [fmt(*s[m]) for m in METRICS]) + " |")
    caption = (
        f"{a.episodes} held-out episodes per row (reset seeds {a.seed}..{a.seed + a.episodes - 1}),"
        f" env kwargs {json.dumps(kw)}; mean ± 95% CI (Student t over episodes)."
    )
    (out / "table.md").write_text(caption + "\n\n" + "\n".join(md) + "\n")
    print(caption)
    print("\n".join(md))

    # verdict against the training criteria (docs/training.md)
    base = rows[0][1]
    lines = [f"# Verdict ({task} task)", ""]
    all_ok = True
    all_checks: list[dict[str, bool]] = []
    for r, _, eps in trained:
        s = summarise(eps)
        lo_trained = s["return"][0] - s["return"][1]
        hi_base = base["return"][0] + base["return"][1]
        beats = lo_trained > hi_base

        def rel(m: str, s: dict = s) -> str:
            return f"{100 * (ratio(s[m][0], base[m][0]) - 1.0):+.1f}%"

        if task == "gait":
            speed = ratio(s["speed_along_path"][0], base["speed_along_path"][0]) - 1.0
            checks = {
                "return CI above the paper's": beats,
                f"speed along path +{100 * speed:.1f}% (>= +15%)": speed >= 0.15,
                f"head swing no worse ({rel('head_swing_rms')})": s["head_swing_rms"][0]
                <= base["head_swing_rms"][0],
                f"cross-track RMSE no worse ({rel('rmse_e_s')})": s["rmse_e_s"][0]
                <= base["rmse_e_s"][0],
                f"torque RMS no worse ({rel('torque_rms')})": s["torque_rms"][0]
                <= base["torque_rms"][0],
            }
        else:
            fewer = 1.0 - ratio(s["events"][0], base["events"][0])
            checks = {
                "return CI above the paper's": beats,
                f"events -{100 * fewer:.1f}% (>= 30% fewer)": fewer >= 0.30,
                f"cross-track RMSE no worse ({rel('rmse_e_s')})": s["rmse_e_s"][0]
                <= base["rmse_e_s"][0],
            }
        ok = all(checks.values())
        all_ok &= ok
        all_checks.append(checks)
        lines.append(f"## {r.name}: {'met' if ok else 'NOT met'}")
        lines += [f"- [{'x' if v else ' '}] {k}" for k, v in checks.items()]
        # not a criterion: the same episodes paired, which removes the scenario variance
        diff = np.asarray(eps["return"]) - np.asarray(rows[0][2]["return"])
        lines.append(f"- (info) paired return difference to the paper's: {fmt(*mean_ci(diff))}")
        sd = np.std(np.asarray(eps["return"]), ddof=1)
        lines.append(
            f"- (info) return per episode: SD {sd:.3g} (the paper's: "
            f"{np.std(np.asarray(rows[0][2]['return']), ddof=1):.3g}) over {len(eps['return'])}"
            " episodes; the CIs above are SD-proportional, the paired one is not"
        )
        for cname, ceps in constants:
            cd = np.asarray(eps["return"]) - np.asarray(ceps["return"])
            lines.append(f"- (info) paired return difference to {cname}: {fmt(*mean_ci(cd))}")
        lines.append("")
    for cname, ceps in constants:  # not PPO: for comparison only
        c = summarise(ceps)
        rels = ", ".join(
            f"{m} {100 * (ratio(c[m][0], base[m][0]) - 1.0):+.1f}%" for m in METRICS[1:]
        )
        cd = np.asarray(ceps["return"]) - np.asarray(rows[0][2]["return"])
        lines.append(
            f"(info, not PPO) {cname}: {rels} relative to the paper's; paired return "
            f"difference {fmt(*mean_ci(cd))}"
        )
    if constants:
        lines.append("")
    seed_means = [summarise(eps)["return"][0] for _, _, eps in trained]
    if len(seed_means) > 1:
        m, h = mean_ci(np.asarray(seed_means))
        apart = m - h > base["return"][0] + base["return"][1]
        lines.append(
            f"Across the {len(seed_means)} training seeds: return {fmt(m, h)} "
            f"(paper parameters {fmt(*base['return'])}); 95% CIs non-overlapping "
            f"(seed-level CI above the paper's): {apart}."
        )
    # paired: each seed's mean return minus the paper's on the same episodes, CI over the seeds
    diffs, dm, dh = paired_return_gap(
        [np.asarray(e["return"]) for _, _, e in trained], np.asarray(rows[0][2]["return"])
    )
    paired_ok = len(diffs) > 1 and bool(dm - dh > 0)
    lines.append(
        "\nPaired (same held-out episodes): per-seed mean return minus the paper's "
        + ", ".join(f"{d:+.4g}" for d in diffs)
        + f"; across the {len(diffs)} training seeds {fmt(dm, dh)} (95% CI, Student t over "
        f"seeds); lower bound > 0: {paired_ok}"
        + ("" if len(diffs) > 1 else " (needs at least 2 training seeds)")
        + "."
    )
    phys_ok = all(all(v for k, v in c.items() if not k.startswith("return")) for c in all_checks)
    lines.append(f"\nAll criteria met for every seed: {all_ok}")
    lines.append(
        "All physical criteria met for every seed and the paired return CI above 0 "
        f"(the paired reading of the return criterion): {phys_ok and paired_ok}"
    )
    (out / "verdict.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    plots(a.runs, trained, baseline, base, kw, out)
    return 0


def plots(runs: list[Path], trained: list, baseline: dict, base: dict, kw: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # learning curves from EvalCallback's evaluations.npz
    fig, ax = plt.subplots(figsize=(7, 4))
    for r in runs:
        f = r / "eval" / "evaluations.npz"
        if f.exists():
            d = np.load(f)
            ax.plot(d["timesteps"], d["results"].mean(axis=1), label=r.name)
    ax.axhline(base["return"][0], color="k", ls="--", label="paper parameters (held-out mean)")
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
    pol = load_sb3_policy(r0 / "model.zip", r0 / "vecnormalize.pkl")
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
