"""The best constant parameters: CMA-ES over the action parameters on the training scenarios.

The fair baseline for a policy that retunes the controller online is the best parameter set
that never changes. This searches it with CMA-ES (the ``cma`` package) over the same action
parameters and ranges as the PPO agent (``--action-mode``, searched in the agent's normalised
action space [-1, 1] with bounds, so every candidate is an action the agent could send) on the
training scenario distribution (``--env-kwargs``, e.g. ``{"scenario": "changing"}``), with a
budget of env steps (decisions) equal to one PPO run's (``--budget-steps``).

Every generation draws ``--episodes`` fresh training episodes (reset seeds from
``numpy.random.SeedSequence(seed)``, disjoint from the held-out seeds 50000.. of
``training/evaluate.py``) and evaluates every candidate of the generation on the same
episodes (common random numbers: candidates are ranked on equal terms). The result is CMA-ES's
final mean (``xfavorite``, less noisy than the best single evaluation).

    python training/best_constant.py --env-kwargs '{"scenario": "changing"}' \\
        --budget-steps 200000 --out results/changing/best_constant

Writes ``best.json`` (``params``: physical values by name, the steps used, the settings) and
``history.csv`` (one row per generation) to ``--out``. ``training/evaluate.py --best-constant
OUT/best.json`` evaluates it on the held-out episodes beside the paper's parameters and PPO.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

from usr_gym.baselines import paper_params
from usr_gym.envs import ActionMap
from usr_gym.evaluate import evaluate


def main(argv: list[str] | None = None) -> int:
    import cma

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--action-mode", default="gait+suppression")
    p.add_argument("--env-kwargs", type=json.loads, default={})
    p.add_argument("--max-episode-time", type=float, default=60.0)
    p.add_argument("--budget-steps", type=int, default=200_000, help="env steps (decisions)")
    p.add_argument("--episodes", type=int, default=8, help="episodes per candidate")
    p.add_argument("--popsize", type=int, default=8)
    p.add_argument("--sigma0", type=float, default=0.3, help="initial step, action units")
    p.add_argument(
        "--start",
        default="paper",
        help='"paper", "middle" of the ranges, or a best.json whose params start the search',
    )
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-wall-minutes", type=float, default=30.0)
    p.add_argument("--out", type=Path, default=Path("results/best_constant"))
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    kw = {"max_episode_time": a.max_episode_time, **a.env_kwargs, "action_mode": a.action_mode}
    amap = ActionMap(a.action_mode, kw.get("action_ranges"))
    if a.start == "middle":
        x0 = np.zeros(amap.dim)
    else:
        pp = paper_params()
        if a.start != "paper":
            pp.update(json.loads(Path(a.start).read_text())["params"])
        x0 = amap.to_action(np.array([pp[n] for n in amap.names], dtype=float))
    x0 = np.clip(np.asarray(x0, dtype=float), -1.0, 1.0)
    es = cma.CMAEvolutionStrategy(
        x0,
        a.sigma0,
        {"bounds": [-1.0, 1.0], "popsize": a.popsize, "seed": a.seed + 1, "verbose": -9},
    )
    seeds = np.random.SeedSequence(a.seed)
    steps = 0
    t0 = time.perf_counter()
    history = []
    gen = 0
    while steps < a.budget_steps and time.perf_counter() - t0 < 60 * a.max_wall_minutes:
        xs = es.ask()
        (ep_seed,) = seeds.spawn(1)[0].generate_state(1) % np.uint32(2**31 - 10_000)
        losses = []
        for x in xs:
            params = dict(zip(amap.names, amap.to_physical(np.asarray(x)), strict=True))
            params = {k: float(v) for k, v in params.items()}
            res = evaluate(params, ["fixed_time"], a.episodes, int(ep_seed), a.num_envs, kw, False)
            e = res["controllers"]["fixed_time"]["episodes"]
            steps += int(np.sum(e["length"]))
            losses.append(-float(np.mean(e["return"])))
        es.tell(xs, losses)
        gen += 1
        fav = dict(zip(amap.names, amap.to_physical(es.result.xfavorite), strict=True))
        history.append(
            {
                "generation": gen,
                "env_steps": steps,
                "best_return": -min(losses),
                "mean_return": -float(np.mean(losses)),
                **{f"mean_{k}": float(v) for k, v in fav.items()},
            }
        )
        print(
            f"gen {gen} steps {steps} best {-min(losses):.3f} mean {-np.mean(losses):.3f} "
            + " ".join(f"{k}={v:.3g}" for k, v in fav.items()),
            flush=True,
        )
    wall = time.perf_counter() - t0
    fav = dict(zip(amap.names, amap.to_physical(es.result.xfavorite), strict=True))
    best = {
        "params": {k: float(v) for k, v in fav.items()},
        "env_steps": steps,
        "generations": gen,
        "wall_seconds": wall,
        "env_kwargs": kw,
        "settings": {k: str(v) if isinstance(v, Path) else v for k, v in vars(a).items()},
    }
    (a.out / "best.json").write_text(json.dumps(best, indent=2))
    if history:
        with open(a.out / "history.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(history[0]))
            w.writeheader()
            w.writerows(history)
    print(json.dumps(best["params"]), f"{steps} env steps, {wall:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
