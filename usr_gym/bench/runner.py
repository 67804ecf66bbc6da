"""The driver of :mod:`usr_gym.bench`: runs the sections (:mod:`.measure`), judges them
(:mod:`.targets`) and writes the report (:mod:`.report`)."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

from . import SECTIONS
from .machine import load_average, machine_info
from .measure import (
    Settings,
    _log,
    _merge,
    section_env_step,
    section_flops,
    section_n_scaling,
    section_numpy_anchor,
    section_ppo,
    section_python_loop,
    section_robot_steps,
    section_vector_env,
)
from .report import to_markdown
from .targets import _cross_reference, compute_targets

__all__ = ["Settings", "_merge", "compute_targets", "main", "run", "to_markdown"]


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if hasattr(x, "item"):  # numpy scalars
        return _jsonable(x.item())
    return x


def run(
    sections: Iterable[str] | None = None,
    quick: bool = False,
    seconds: float | None = None,
    out: Path | str | None = None,
) -> dict[str, Any]:
    """Run the selected sections (all by default); write ``out/bench.json`` and
    ``out/bench.md`` if ``out`` is given. Returns the results dict (``"markdown"`` included)."""
    chosen = list(SECTIONS) if sections is None else list(sections)
    unknown = [x for x in chosen if x not in SECTIONS and x != "targets"]
    if unknown:
        raise ValueError(f"unknown sections {unknown}; choose from {list(SECTIONS)}")
    s = Settings.quick_preset(seconds) if quick else Settings.full(seconds)
    t0 = time.perf_counter()
    res: dict[str, Any] = {
        "settings": asdict(s),
        "sections_run": [x for x in SECTIONS if x in chosen],
        "load_average_start": load_average(),
        "machine": machine_info(),
    }
    runners: dict[str, Callable[[], dict[str, Any]]] = {
        "robot_steps": lambda: section_robot_steps(s),
        "n_scaling": lambda: section_n_scaling(s),
        "numpy_anchor": lambda: section_numpy_anchor(s),
        "flops": lambda: section_flops(s, res),
        "vector_env": lambda: section_vector_env(s),
        "env_step": lambda: section_env_step(s),
        "python_loop": lambda: section_python_loop(s),
        "ppo": lambda: section_ppo(s),
    }
    res["skipped"] = {}
    for name in res["sections_run"]:
        _log(f"--- {name}")
        try:
            res[name] = runners[name]()
        except ImportError as e:  # gymnasium / stable-baselines3 / torch not installed
            res["skipped"][name] = f"{type(e).__name__}: {e}"
            _log(f"{name} skipped: {e}")
    _cross_reference(res, s)
    res["targets"] = compute_targets(res, s)
    res["load_average_end"] = load_average()
    res["elapsed_s"] = time.perf_counter() - t0
    res = _jsonable(res)
    md = to_markdown(res)
    if out is not None:
        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        (d / "bench.json").write_text(json.dumps(res, indent=2) + "\n")
        (d / "bench.md").write_text(md + "\n")
    res["markdown"] = md
    return res


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m usr_gym.bench",
        description="Throughput benchmark of usr-gym (BatchSimulator, numpy anchor, VectorEnv, "
        "Python loop, N scaling, PPO, FLOP rate); writes DIR/bench.json and DIR/bench.md and "
        "prints the Markdown.",
    )
    p.add_argument("--out", type=Path, default=Path("bench_out"), help="output directory")
    p.add_argument("--quick", action="store_true", help="tiny sizes and short timings (CI)")
    p.add_argument(
        "--sections",
        nargs="+",
        default=None,
        metavar="NAME",
        help=f"sections to run (default all): {', '.join(SECTIONS)}; comma separated or spaced",
    )
    p.add_argument("--seconds", type=float, default=None, help="time per measurement, s")
    a = p.parse_args(argv)
    sections = None
    if a.sections:
        sections = [x for part in a.sections for x in part.split(",") if x]
    try:
        res = run(sections, quick=a.quick, seconds=a.seconds, out=a.out)
    except ValueError as e:
        p.error(str(e))
    print(res["markdown"])
    with contextlib.suppress(Exception):
        _log(f"wrote {a.out / 'bench.json'} and {a.out / 'bench.md'}")
    return 0
