"""Shared machinery of the reproduction: settings, run specifications, the batch runner, the
progress bar, the parameter registry and the table writer.

Every experiment module plans its runs as :class:`RunSpec` objects (one Rust
:class:`usr_gym.BatchSimulator` per distinct configuration, one robot per variant that only
differs in per-robot settable parameters). :func:`run_all` executes every planned spec, the
largest first, on a thread pool (stepping releases the GIL, so the runs share the cores), and
records the time series of each robot by reading ``state()`` and ``link_positions()`` between
chunks of steps.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

import usr_gym

# --------------------------------------------------------------------------------------------
# settings

#: the paper's implied run length, s: Table 7's 53,745 time-triggered iterations at dt = 1 ms
PAPER_RUN_S = 53.745


@dataclass(frozen=True)
class Settings:
    """Durations, sampling and sweep grids of one reproduction (full or ``--quick``).

    All times in s. ``t_main`` is the length of the path-following runs of Tables 5-7, the
    look-ahead and the initial-state study: 53.745 s, the run the paper implies (Table 7's
    53,745 time-triggered solver iterations, one per 1 ms step). ``t_ss`` starts the
    steady-state window used for "max steady-state error" and the steady velocity. ``t_long``
    is the supplementary run of the same scenario (the time the Table 4 robot, about 0.06 m/s
    along the path, needs to follow the whole default 33.0 m path), with its own steady window
    from ``t_ss_long``; its rows are labelled as supplementary wherever they appear.
    """

    quick: bool
    seed: int
    t_main: float
    t_ss: float
    t_long: float
    t_ss_long: float
    record_dt: float
    fine_dt: float
    fine_until: float
    t_intervals: float
    t_observer: float
    t_sweep: float
    t_sweep_warm: float
    sweep_varsigma: tuple[float, ...]
    sweep_varsigma_kappa: float
    sweep_kappa: tuple[float, ...]
    sweep_kappa_varsigma: float
    t_view: float
    lemma4_points: int
    workers: int

    @staticmethod
    def make(quick: bool, seed: int = 0, workers: int | None = None) -> Settings:
        """The full reproduction, or the ``--quick`` one (short runs, small sweeps)."""
        w = workers if workers is not None else max(1, os.cpu_count() or 1)
        if quick:
            return Settings(
                quick=True,
                seed=seed,
                t_main=24.0,
                t_ss=12.0,
                t_long=36.0,
                t_ss_long=18.0,
                record_dt=0.05,
                fine_dt=0.005,
                fine_until=6.0,
                t_intervals=6.0,
                t_observer=6.0,
                t_sweep=12.0,
                t_sweep_warm=6.0,
                sweep_varsigma=(0.1, 0.5, 2.0),
                sweep_varsigma_kappa=3.0,
                sweep_kappa=(1.0, 4.0),
                sweep_kappa_varsigma=1.0,
                t_view=10.0,
                lemma4_points=13,
                workers=w,
            )
        return Settings(
            quick=False,
            seed=seed,
            t_main=PAPER_RUN_S,
            t_ss=30.0,
            t_long=520.0,
            t_ss_long=60.0,
            record_dt=0.1,
            fine_dt=0.002,
            fine_until=20.0,
            t_intervals=60.0,
            t_observer=60.0,
            t_sweep=120.0,
            t_sweep_warm=40.0,
            sweep_varsigma=(0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0),
            sweep_varsigma_kappa=3.0,
            sweep_kappa=(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0),
            sweep_kappa_varsigma=1.0,
            t_view=60.0,
            lemma4_points=61,
            workers=w,
        )


def make_config(**overrides: Any) -> dict[str, Any]:
    """A full, validated config: the project defaults with dotted-key overrides."""
    return usr_gym.load_config(None, **overrides)


# --------------------------------------------------------------------------------------------
# progress bar


class Progress:
    """A small text progress bar on stderr (thread-safe; no dependencies).

    Units are estimated core-seconds of work. On a terminal the bar is redrawn in place at most
    ten times a second; otherwise a line is printed every 5 %.
    """

    def __init__(self, total: float, stream: TextIO | None = None, enabled: bool = True) -> None:
        self.total = max(float(total), 1e-9)
        self.done = 0.0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.label = ""
        self.t0 = time.monotonic()
        self._lock = threading.Lock()
        self._last_draw = 0.0
        self._last_pct = -5
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def advance(self, units: float, label: str | None = None) -> None:
        """Add ``units`` of finished work (and optionally change the label)."""
        with self._lock:
            self.done = min(self.total, self.done + units)
            if label is not None:
                self.label = label
            self._draw(force=False)

    def set_label(self, label: str) -> None:
        """Show what is running now."""
        with self._lock:
            self.label = label
            self._draw(force=False)

    def close(self) -> None:
        """Draw the final state and end the line."""
        with self._lock:
            self.done = self.total
            self._draw(force=True)
            if self.enabled and self._tty:
                self.stream.write("\n")
                self.stream.flush()

    def _line(self) -> str:
        frac = self.done / self.total
        width = 30
        filled = round(width * frac)
        elapsed = time.monotonic() - self.t0
        eta = elapsed * (1 - frac) / frac if frac > 0.02 else float("nan")
        eta_s = "?" if not math.isfinite(eta) else _fmt_time(eta)
        bar = "#" * filled + "." * (width - filled)
        return (
            f"[{bar}] {100 * frac:5.1f}% {_fmt_time(elapsed)} elapsed, ~{eta_s} left"
            f" | {self.label[:40]}"
        )

    def _draw(self, force: bool) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self._tty:
            if force or now - self._last_draw > 0.1:
                self.stream.write("\r" + self._line().ljust(110))
                self.stream.flush()
                self._last_draw = now
        else:
            pct = int(100 * self.done / self.total)
            if force or pct >= self._last_pct + 5:
                self._last_pct = pct - pct % 5
                self.stream.write(self._line() + "\n")
                self.stream.flush()


def _fmt_time(s: float) -> str:
    s = max(0.0, s)
    if s < 60:
        return f"{s:.0f}s"
    return f"{int(s // 60)}m{int(s % 60):02d}s"


# --------------------------------------------------------------------------------------------
# runs

#: channels of ``BatchSimulator.state()`` recorded for every robot
CHANNELS: tuple[str, ...] = (
    "t",
    "px",
    "py",
    "theta",
    "v_t",
    "v_n",
    "e_s",
    "e_theta",
    "theta_ref",
    "phi_0",
    "s",
    "gamma",
    "kappa",
    "delta",
    "head_rel",
    "events",
    "phi",
    "v_phi",
    "phi_d",
    "u",
    "d",
    "zhat_1",
    "zhat_2",
    "zhat_3",
)

#: estimated core-seconds per simulated robot-second, by observer kind (measured on the
#: 2-core development machine; only used to weight the progress bar and to schedule runs)
COST_PER_ROBOT_S: dict[str, float] = {"fixed_time": 0.012, "linear": 0.0025, "none": 0.002}


@dataclass
class RunSpec:
    """One batch of robots sharing a configuration.

    ``params`` maps a settable ``section.key`` to one value per robot (``labels`` names the
    robots). ``mode = "batch"`` records the channels of :data:`CHANNELS` and the link positions
    every ``record_dt`` (every ``fine_dt`` before ``fine_until``); ``mode = "events"`` runs
    :func:`usr_gym.simulate` for one robot with ``record_every = 1`` and keeps only the event
    flags (for inter-event intervals).
    """

    name: str
    config: dict[str, Any]
    duration: float
    labels: list[str]
    params: dict[str, list[float]] = field(default_factory=dict)
    record_dt: float = 0.1
    fine_dt: float | None = None
    fine_until: float = 0.0
    seed: int = 0
    mode: str = "batch"
    purpose: str = ""

    def __post_init__(self) -> None:
        self.config = usr_gym.validate_config(self.config)
        for key, vals in self.params.items():
            if len(vals) != len(self.labels):
                raise ValueError(f"{self.name}: {key} has {len(vals)} values for {self.labels}")
        if self.mode not in ("batch", "events"):
            raise ValueError(f"{self.name}: unknown mode {self.mode}")
        if self.mode == "events" and (self.params or len(self.labels) != 1):
            raise ValueError(f"{self.name}: events mode runs one robot without params")

    def cost(self) -> float:
        """Estimated core-seconds."""
        per = COST_PER_ROBOT_S.get(self.config["observer"]["kind"], 0.01)
        if self.config["trigger"]["kind"] == "time":
            per *= 1.15
        extra = 0.0
        if self.mode == "batch":
            extra = 3e-5 * self.duration / self.record_dt
        else:
            extra = 2e-5 * self.duration / self.config["dt"]
        return per * self.duration * len(self.labels) + extra

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (for the params file)."""
        robots = []
        for i, label in enumerate(self.labels):
            robots.append({"label": label, "set_params": {k: v[i] for k, v in self.params.items()}})
        return {
            "purpose": self.purpose,
            "mode": self.mode,
            "duration_s": self.duration,
            "record_dt_s": self.record_dt if self.mode == "batch" else self.config["dt"],
            "fine_dt_s": self.fine_dt,
            "fine_until_s": self.fine_until,
            "seed": self.seed,
            "robots": robots,
            "config": self.config,
        }

    def same_as(self, other: RunSpec) -> bool:
        """Whether two specs describe the identical run."""
        return self.describe() == other.describe()


@dataclass
class RunResult:
    """Time series (one dict per robot) and end-of-run metrics of a :class:`RunSpec`."""

    spec: RunSpec
    series: list[dict[str, np.ndarray]]
    metrics: list[dict[str, float]]
    wall: float
    diverged: list[str | None]
    path: tuple[np.ndarray, np.ndarray] | None = None

    def robot(self, label: str) -> int:
        """Index of the robot named ``label``."""
        return self.spec.labels.index(label)

    def ts(self, label: str) -> dict[str, np.ndarray]:
        """Time series of robot ``label``."""
        return self.series[self.robot(label)]

    def m(self, label: str) -> dict[str, float]:
        """Metrics of robot ``label``."""
        return self.metrics[self.robot(label)]


def _sample_times(spec: RunSpec, dt: float) -> list[int]:
    """Step indices (after which a sample is taken), increasing, ending at the last step."""
    n_total = round(spec.duration / dt)
    steps: list[int] = []
    k = 0
    fine = round(spec.fine_dt / dt) if spec.fine_dt else 0
    coarse = max(1, round(spec.record_dt / dt))
    fine_end = round(spec.fine_until / dt)
    while k < n_total:
        inc = fine if (fine and k < fine_end) else coarse
        k = min(n_total, k + inc)
        steps.append(k)
    return steps


def _run_batch(spec: RunSpec, progress: Progress | None, num_threads: int | None) -> RunResult:
    t0 = time.monotonic()
    k = len(spec.labels)
    sim = usr_gym.BatchSimulator(spec.config, k, seed=spec.seed, num_threads=num_threads)
    for key, vals in spec.params.items():
        sim.set_params(key, np.asarray(vals, dtype=float))
    sim.reset(seed=spec.seed)
    dt = sim.dt
    samples = _sample_times(spec, dt)
    rows: list[dict[str, np.ndarray]] = []
    lx_rows: list[np.ndarray] = []
    ly_rows: list[np.ndarray] = []

    def record() -> None:
        st = sim.state()
        rows.append({c: st[c] for c in CHANNELS})
        lx, ly = sim.link_positions()
        lx_rows.append(lx)
        ly_rows.append(ly)

    record()
    done = 0
    unit = spec.cost() / max(1, len(samples))
    for target in samples:
        sim.step(target - done)
        done = target
        record()
        if progress is not None:
            progress.advance(unit, spec.name)
    metrics_arr = sim.metrics()
    metrics = [{m: float(v[i]) for m, v in metrics_arr.items()} for i in range(k)]
    series: list[dict[str, np.ndarray]] = []
    for i in range(k):
        ts = {c: np.array([r[c][i] for r in rows]) for c in CHANNELS}
        ts["events"] = ts["events"].astype(float)
        ts["link_x"] = np.array([r[i] for r in lx_rows])
        ts["link_y"] = np.array([r[i] for r in ly_rows])
        series.append(ts)
    return RunResult(
        spec, series, metrics, time.monotonic() - t0, sim.diverged_reasons(), sim.path_points()
    )


def _run_events(spec: RunSpec, progress: Progress | None) -> RunResult:
    t0 = time.monotonic()
    run = usr_gym.simulate(spec.config, spec.duration, record_every=1, seed=spec.seed)
    info = run["info"]
    ts = {"t": run["t"], "event": run["event"], "events": run["events"]}
    m = dict(info["metrics"])
    for key in ("events", "evaluations", "steps"):
        m[key] = float(info[key])
    mi = info["min_interval_steps"]
    m["min_interval_steps"] = float(mi) if mi is not None else float("nan")
    del run
    if progress is not None:
        progress.advance(spec.cost(), spec.name)
    return RunResult(spec, [ts], [m], time.monotonic() - t0, [info["diverged_reason"]])


def run_all(
    specs: Sequence[RunSpec], progress: Progress | None, workers: int
) -> dict[str, RunResult]:
    """Run every spec (largest first) on ``workers`` threads; results by spec name."""
    order = sorted(specs, key=lambda s: -s.cost())
    results: dict[str, RunResult] = {}
    lock = threading.Lock()

    def one(spec: RunSpec) -> None:
        if spec.mode == "events":
            res = _run_events(spec, progress)
        else:
            res = _run_batch(spec, progress, num_threads=1 if workers > 1 else None)
        with lock:
            results[spec.name] = res

    if workers <= 1:
        for s in order:
            one(s)
    else:
        with ThreadPoolExecutor(max_workers=workers) as ex:
            for fut in [ex.submit(one, s) for s in order]:
                fut.result()
    return results


class Plan:
    """The runs planned by all experiments (identical duplicates are merged)."""

    def __init__(self) -> None:
        self.specs: dict[str, RunSpec] = {}

    def add(self, spec: RunSpec) -> RunSpec:
        """Add ``spec``; a spec of the same name must be identical."""
        old = self.specs.get(spec.name)
        if old is not None:
            if not old.same_as(spec):
                raise ValueError(f"two different runs are both named {spec.name!r}")
            return old
        self.specs[spec.name] = spec
        return spec

    def extend(self, specs: Iterable[RunSpec]) -> None:
        """Add several specs."""
        for s in specs:
            self.add(s)

    def cost(self) -> float:
        """Estimated core-seconds of all runs."""
        return sum(s.cost() for s in self.specs.values())


# --------------------------------------------------------------------------------------------
# signal helpers


def settling_time(t: np.ndarray, x: np.ndarray, band: float) -> float:
    """Time after which ``|x|`` stays at or below ``band`` to the end (NaN if it never does).

    Same definition as the Rust metric ``settling_time`` (the sample after the last one above
    the band), but on the recorded samples.
    """
    above = np.nonzero(np.abs(x) > band)[0]
    if above.size == 0:
        return float(t[0])
    if above[-1] == len(x) - 1:
        return float("nan")
    return float(t[above[-1] + 1])


def moving_mean(t: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    """Trailing time-weighted moving average of ``x`` over ``window`` seconds.

    Trapezoidal, so unevenly spaced samples (fine, then coarse recording) are weighted by the
    time they cover; shorter than ``window`` at the start.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(t))])
    t_lo = np.maximum(t - window, t[0])
    span = t - t_lo
    avg = (cum - np.interp(t_lo, t, cum)) / np.where(span > 0, span, 1.0)
    return np.where(span > 0, avg, x)


def steady_mask(t: np.ndarray, t_ss: float) -> np.ndarray:
    """Samples of the steady-state window ``t >= t_ss``."""
    return t >= t_ss - 1e-9


def time_weighted_mean(t: np.ndarray, x: np.ndarray) -> float:
    """Trapezoidal time average (samples may be unevenly spaced)."""
    if len(t) < 2:
        return float(x[0]) if len(x) else float("nan")
    return float(np.trapezoid(x, t) / (t[-1] - t[0]))


def time_weighted_rms(t: np.ndarray, x: np.ndarray) -> float:
    """Trapezoidal time RMS."""
    return math.sqrt(max(0.0, time_weighted_mean(t, np.asarray(x) ** 2)))


# --------------------------------------------------------------------------------------------
# tables


@dataclass
class Table:
    """A result table, written as ``<name>.csv`` and ``<name>.md``."""

    name: str
    title: str
    columns: list[str]
    rows: list[list[Any]]
    notes: list[str] = field(default_factory=list)

    def write(self, out: Path) -> list[Path]:
        """Write the CSV and Markdown files into ``out``; return their paths."""
        out.mkdir(parents=True, exist_ok=True)
        p_csv = out / f"{self.name}.csv"
        with p_csv.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self.columns)
            for r in self.rows:
                w.writerow([_csv_cell(v) for v in r])
        p_md = out / f"{self.name}.md"
        p_md.write_text(self.markdown(heading=True))
        return [p_csv, p_md]

    def markdown(self, heading: bool = False) -> str:
        """The table as Markdown (with its title and notes when ``heading``)."""
        lines: list[str] = []
        if heading:
            lines += [f"### {self.title}", ""]
        lines.append("| " + " | ".join(_md(c) for c in self.columns) + " |")
        lines.append("|" + "|".join("---" for _ in self.columns) + "|")
        for r in self.rows:
            lines.append("| " + " | ".join(_md(fmt(v)) for v in r) + " |")
        if heading and self.notes:
            lines.append("")
            lines += [f"- {n}" for n in self.notes]
        return "\n".join(lines) + "\n"

    def column(self, name: str) -> list[Any]:
        """Values of one column."""
        j = self.columns.index(name)
        return [r[j] for r in self.rows]


def _md(text: str) -> str:
    """Escape the pipes of a Markdown table cell (``|e_s|``)."""
    return text.replace("|", "\\|")


def _csv_cell(v: Any) -> Any:
    if isinstance(v, float | np.floating):
        return repr(float(v))
    if isinstance(v, np.integer):
        return int(v)
    return v


def fmt(v: Any, digits: int = 4) -> str:
    """Human-readable cell: floats with ``digits`` significant digits, NaN as an em dash."""
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return f"{int(v):,}"
    if isinstance(v, float | np.floating):
        f = float(v)
        if not math.isfinite(f):
            return "—"
        if f != 0 and (abs(f) >= 1e5 or abs(f) < 1e-3):
            return f"{f:.{digits - 1}e}"
        return f"{f:.{digits}g}"
    return str(v)


def pct(x: float, ref: float) -> float:
    """``100 x / ref``."""
    return 100.0 * x / ref if ref else float("nan")


# --------------------------------------------------------------------------------------------
# context


@dataclass
class Context:
    """Where an experiment writes, and what it used."""

    out: Path
    settings: Settings
    results: dict[str, RunResult] = field(default_factory=dict)
    tables: list[Table] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    headline: dict[str, Any] = field(default_factory=dict)
    extra_params: dict[str, Any] = field(default_factory=dict)
    on_figure: Callable[[], None] | None = None

    @property
    def fig_dir(self) -> Path:
        """Directory of the PNG figures."""
        d = self.out / "figures"
        d.mkdir(parents=True, exist_ok=True)
        return d

    def add_table(self, table: Table) -> Table:
        """Write ``table`` and remember it."""
        table.write(self.out)
        self.tables.append(table)
        return table

    def figure_done(self, path: Path) -> None:
        """Remember a written figure."""
        self.figures.append(path)
        if self.on_figure is not None:
            self.on_figure()


def write_json(path: Path, obj: Any) -> None:
    """JSON with NaN written as null."""

    def clean(o: Any) -> Any:
        if isinstance(o, dict):
            return {str(k): clean(v) for k, v in o.items()}
        if isinstance(o, list | tuple):
            return [clean(v) for v in o]
        if isinstance(o, float | np.floating):
            f = float(o)
            return f if math.isfinite(f) else None
        if isinstance(o, np.integer):
            return int(o)
        if isinstance(o, np.ndarray):
            return clean(o.tolist())
        return o

    path.write_text(json.dumps(clean(obj), indent=1, allow_nan=False) + "\n")
