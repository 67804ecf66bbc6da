"""Ray: start or join a cluster, ship this package's code to the workers, run a Tune grid."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from typing import Any


def init_ray(args: argparse.Namespace) -> bool:
    """Start or join Ray; True when this call started it (and so should shut it down)."""
    import ray

    if ray.is_initialized():
        return False
    address = args.address or os.environ.get("RAY_ADDRESS") or None
    if address:
        ray.init(address=address)
    else:
        # "local": a new Ray of this process, even if `ray start` runs a cluster on this machine
        ray.init(
            address="local",
            num_cpus=args.num_cpus or os.cpu_count() or 1,
            include_dashboard=False,
        )
    return True


def ship_by_value(*modules: Any) -> None:
    """Make Ray pickle these modules' code by value, so workers need not import them by name
    (``training/`` is not installed; on a cluster it does not even exist on the other nodes)."""
    from ray import cloudpickle

    for m in modules:
        if m.__name__ != "__main__":
            cloudpickle.register_pickle_by_value(m)


def run_tune(
    trainable: Callable[..., None],
    param_space: dict[str, Any],
    args: argparse.Namespace,
    name: str,
) -> list[dict[str, Any]]:
    """Run the Tune grid; one dict per trial (its reported metrics, or its error)."""
    from ray import tune

    storage = args.storage or str((args.out / "ray_results").resolve())
    tuner = tune.Tuner(
        tune.with_resources(trainable, {"cpu": args.cpus_per_trial}),
        param_space=param_space,
        tune_config=tune.TuneConfig(
            num_samples=1,
            max_concurrent_trials=args.max_concurrent or None,
            reuse_actors=True,
        ),
        run_config=tune.RunConfig(
            name=name,
            storage_path=storage,
            verbose=0 if args.quiet else 1,
            failure_config=tune.FailureConfig(max_failures=0),
        ),
    )
    grid = tuner.fit()
    rows = []
    for r in grid:
        if r.error is not None:
            rows.append({"error": f"{type(r.error).__name__}: {r.error}"[:500], "config": r.config})
        else:
            rows.append(dict(r.metrics or {}))
    return rows


def cluster_summary() -> dict[str, Any]:
    import ray

    res = ray.cluster_resources()
    return {
        "ray_version": ray.__version__,
        "nodes": len([n for n in ray.nodes() if n.get("Alive")]),
        "cluster_cpus": float(res.get("CPU", 0.0)),
    }
