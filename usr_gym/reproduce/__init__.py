"""Reproduce the paper's Tables 5-7 and figures with one command.

    python -m usr_gym.reproduce --out DIR [--quick] [--seed S] [--workers W]

Writes into ``DIR``: the tables as CSV and Markdown (``table5_path_following``,
``table6_velocity``, ``table7_triggering``, ``guidance_gains``, ``lookahead_settling``,
``initial_states``, ``observer_estimation``, ``observer_analysis``, ``suppression_sweep``,
``lemma4_settling``, ``lemma4_grid``, ``viewcone``), the figures as PNG under
``DIR/figures``, ``params.json`` (every config used, complete, with the per-robot parameters,
durations and seed) and ``summary.md`` (our numbers beside the paper's). ``--quick`` runs the
same pipeline with short runs and small sweeps (for tests; its numbers are not meaningful).

Modules: :mod:`.common` (settings, runner, progress bar, tables), :mod:`.tables` (Tables 5-7,
Figs. 8-13), :mod:`.lookahead` (Figs. 4-5), :mod:`.initial_states` (Figs. 6-7),
:mod:`.observer` (Figs. 14-18), :mod:`.suppression` (Figs. 19-23), :mod:`.lemma4`,
:mod:`.viewcone` (beyond the paper, cf. Fig. 24-25), :mod:`.figures`, :mod:`.summary`.
"""

from __future__ import annotations

import dataclasses
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import usr_gym

from . import initial_states, lemma4, lookahead, observer, summary, suppression, tables, viewcone
from .common import Context, Plan, Progress, Settings, run_all, write_json

#: experiments with simulation runs, in report order
EXPERIMENTS = (tables, lookahead, initial_states, observer, suppression, viewcone)

#: tables written by every run (each as .csv and .md)
EXPECTED_TABLES: tuple[str, ...] = (
    "table5_path_following",
    "table6_velocity",
    "table7_triggering",
    "guidance_gains",
    "lookahead_settling",
    "initial_states",
    "observer_estimation",
    "observer_analysis",
    "suppression_sweep",
    "lemma4_settling",
    "lemma4_grid",
    "viewcone",
)

#: figures written by every run (PNG, under figures/)
EXPECTED_FIGURES: tuple[str, ...] = (
    "fig04_lookahead_path",
    "fig05_lookahead_heading",
    "fig06_initial_states_joints",
    "fig07_initial_states_path",
    "fig08_controllers_path",
    "fig09_controllers_heading",
    "fig10_controllers_joint5",
    "fig11_controllers_torque",
    "fig12_triggers_path",
    "fig13_trigger_intervals",
    "fig14_observer_state",
    "fig15_observer_external",
    "fig16_observer_composite",
    "fig17_observer_phi",
    "fig18_observer_v_phi",
    "fig19_suppression_joints",
    "fig20_suppression_joints",
    "fig21_suppression_joints",
    "fig22_suppression_joints",
    "fig19_22_suppression_amplitudes",
    "fig23_suppression_velocity",
    "lemma4_settling",
    "fig24_viewcone",
    "fig25_head_joints",
)

#: progress-bar weight of one figure, estimated core-seconds
FIGURE_COST = 0.5


def reproduce(
    out: str | Path,
    quick: bool = False,
    seed: int = 0,
    workers: int | None = None,
    progress: bool = True,
    command: str | None = None,
) -> dict[str, Any]:
    """Run every experiment and write tables, figures, ``params.json`` and ``summary.md``.

    Returns a dict with ``out``, ``tables``, ``figures``, ``headline`` (the numbers of the
    summary) and ``wall_s``.
    """
    t0 = time.monotonic()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    s = Settings.make(quick, seed, workers)
    plan = Plan()
    for mod in EXPERIMENTS:
        plan.extend(mod.plan(s))
    total = plan.cost() + lemma4.cost(s) + FIGURE_COST * len(EXPECTED_FIGURES)
    bar = Progress(total, enabled=progress)
    bar.set_label("simulating")
    results = run_all(list(plan.specs.values()), bar, s.workers)
    t_sim = time.monotonic() - t0
    ctx = Context(out=out, settings=s, results=results)
    ctx.on_figure = lambda: bar.advance(FIGURE_COST, "figures")
    for mod in (*EXPERIMENTS, lemma4):
        bar.set_label(f"report: {mod.__name__.rsplit('.', 1)[-1]}")
        mod.report(ctx)
    bar.advance(lemma4.cost(s))
    wall = time.monotonic() - t0
    cmd = command or "python -m usr_gym.reproduce " + shlex.join(
        [f"--out={out}"] + (["--quick"] if quick else []) + [f"--seed={seed}"]
    )
    files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    files += [f for f in ("params.json", "summary.md") if f not in files]
    params = {
        "command": cmd,
        "seed": seed,
        "quick": quick,
        "usr_gym_version": usr_gym.__version__,
        "settings": dataclasses.asdict(s),
        "how_to_repeat": (
            "For each run: sim = usr_gym.BatchSimulator(config, len(robots), seed=seed); for "
            "each key of robots[i].set_params: sim.set_params(key, [r['set_params'][key] for r "
            "in robots]); sim.reset(seed=seed); step duration_s / config['dt'] steps. Results "
            "are bit-identical for any number of threads. Runs of mode 'events' are "
            "usr_gym.simulate(config, duration_s, record_every=1, seed=seed)."
        ),
        "runs": {name: spec.describe() for name, spec in sorted(plan.specs.items())},
        "run_wall_s": {name: r.wall for name, r in sorted(results.items())},
        "diverged": {name: r.diverged for name, r in sorted(results.items()) if any(r.diverged)},
        **ctx.extra_params,
        "simulation_wall_s": t_sim,
        "wall_s": wall,
    }
    write_json(out / "params.json", params)
    summary.write(
        ctx, {"command": cmd, "wall_s": wall, "version": usr_gym.__version__, "files": files}
    )
    bar.close()
    return {
        "out": out,
        "tables": [t.name for t in ctx.tables],
        "figures": [p.stem for p in ctx.figures],
        "headline": ctx.headline,
        "wall_s": wall,
    }


def main(argv: list[str] | None = None) -> int:
    """The ``python -m usr_gym.reproduce`` command line."""
    import argparse

    p = argparse.ArgumentParser(
        prog="python -m usr_gym.reproduce",
        description="Reproduce the paper's Tables 5-7 and figures (Shi, Liu, Han 2026).",
    )
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--quick", action="store_true", help="short runs, small sweeps (< 1 min)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--workers", type=int, default=None, help="worker threads (default: cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    a = p.parse_args(argv)
    if a.seed < 0:
        p.error("--seed must be >= 0")
    if a.workers is not None and a.workers < 1:
        p.error("--workers must be >= 1")
    args = sys.argv[1:] if argv is None else argv
    cmd = "python -m usr_gym.reproduce " + shlex.join(args)
    res = reproduce(a.out, a.quick, a.seed, a.workers, not a.no_progress, cmd)
    print(
        f"wrote {len(res['tables'])} tables and {len(res['figures'])} figures to {res['out']} "
        f"in {res['wall_s']:.1f} s; see {res['out'] / 'summary.md'}"
    )
    return 0
