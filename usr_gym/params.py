"""The run-time parameters: every parameter settable per robot between steps.

:func:`param_specs` returns the core's table (``usr_core::sim::params::PARAMS``): one frozen
:class:`ParamSpec` per ``section.key`` that :meth:`usr_gym.BatchSimulator.set_params` accepts,
with its unit, allowed range (what the core's validation accepts), the action range and scale
of the eight RL action parameters, the default, the paper's value with its table or equation,
and a one-line description. The environments' action table
(:data:`usr_gym.envs.ACTION_PARAMS`), the paper's parameter values
(:data:`usr_gym.baselines.PAPER_GAIT_PARAMS`) and the parameter tables of the documentation are
built from it; :func:`print_tables` prints the documentation's tables
(``python -c "from usr_gym.params import print_tables; print_tables()"``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Literal

from . import _core

__all__ = [
    "ActionRange",
    "ParamSpec",
    "action_table_markdown",
    "param_spec",
    "param_specs",
    "param_table_markdown",
    "print_tables",
]


@dataclasses.dataclass(frozen=True)
class ActionRange:
    """The range an action in ``[-1, 1]`` maps onto (the env's default ``action_ranges``).

    Attributes:
        lo: value at action -1.
        hi: value at action +1.
        scale: ``"linear"`` (``p = lo + (a + 1)/2 (hi - lo)``) or ``"log"`` (the same in
            ``log p``).
    """

    lo: float
    hi: float
    scale: Literal["linear", "log"]


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One run-time parameter (a row of the core's table).

    Attributes:
        key: the config's dotted key, ``section.field`` (the name for ``set_params``).
        section, field: the two parts of ``key``.
        name: short name, unique (the action parameter's name where there is one).
        unit: unit (``"1"`` for dimensionless, ``^`` for powers: ``"rad^2"``).
        kind: ``"real"`` or ``"bool"`` (a switch, set and read as 0 or 1).
        lo, hi, lo_open, hi_open: the allowed range (``hi`` may be ``inf``, never reached).
        allowed: the range in words: ``"[0, 0.5]"``, ``"(0, 20]"``, ``"> 0"``, ``">= 0"``.
        action: the action range and scale of the RL action parameters, else ``None``.
        default: the default (``usr_gym.default_config()``'s value); ``None`` where it is derived
            from the robot (``heading.phi_0_max``).
        paper: the paper's value, ``None`` where the paper gives none.
        paper_source: where the paper gives it (a table, an equation or a section).
        description: what the parameter does, in one line.
    """

    key: str
    section: str
    field: str
    name: str
    unit: str
    kind: Literal["real", "bool"]
    lo: float
    hi: float
    lo_open: bool
    hi_open: bool
    allowed: str
    action: ActionRange | None
    default: float | None
    paper: float | None
    paper_source: str | None
    description: str

    def contains(self, value: float) -> bool:
        """Whether the core accepts ``value`` for this parameter (a switch: 0 or 1).

        ``trigger.sigma_0`` also accepts 0 when ``trigger.kind`` is ``"time"``; this is the
        range of the static and dynamic rules.
        """
        v = float(value)
        if self.kind == "bool":
            return v in (0.0, 1.0)
        if not math.isfinite(v):
            return False
        above = v > self.lo if self.lo_open else v >= self.lo
        below = v < self.hi if self.hi_open else v <= self.hi
        return above and below

    @property
    def allowed_phrase(self) -> str:
        """The range as the core's error messages word it: ``"in [0, 0.5]"``, ``"> 0"``."""
        return f"in {self.allowed}" if self.allowed[0] in "[(" else self.allowed


@functools.cache
def param_specs() -> tuple[ParamSpec, ...]:
    """Every parameter settable per robot at run time, in the core's table order (by section:
    gait, suppression, trigger, heading, current, disturbance; within a section by the config's
    field order). The rows with an ``action`` are the RL action parameters, in the order of the
    observation's ``param_*`` elements."""
    out = []
    for row in _core.param_specs():
        a = row["action"]
        action = None if a is None else ActionRange(float(a["lo"]), float(a["hi"]), a["scale"])
        out.append(ParamSpec(**{**row, "action": action}))
    return tuple(out)


def param_spec(key: str) -> ParamSpec:
    """The row of ``key`` (``section.field``); ``ValueError`` listing the keys if unknown."""
    for s in param_specs():
        if s.key == key:
            return s
    raise ValueError(f"unknown run-time parameter {key!r}; known: {[s.key for s in param_specs()]}")


# ---------------------------------------------------------------- documentation tables


def fmt_number(v: float | None) -> str:
    """A table cell for a number: 4 significant digits, exponents without padding
    (``8e-6``, ``1.571``), ``–`` for ``None``."""
    if v is None:
        return "–"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    s = f"{v:.4g}" if v == 0 or 1e-3 <= abs(v) < 1e6 else f"{v:.3e}"
    if "e" in s:
        mant, exp = s.split("e")
        if "." in mant:
            mant = mant.rstrip("0").rstrip(".")
        s = f"{mant}e{int(exp)}"
    return s


def fmt_unit(unit: str) -> str:
    """A table cell for a unit: ``–`` for dimensionless, superscript squares (``rad²``)."""
    if unit == "1":
        return "–"
    return unit.replace("^2", "²")


def _allowed_cell(s: ParamSpec) -> str:
    if s.kind == "bool":
        return "0 or 1"
    if math.isinf(s.hi):
        return f"{'>' if s.lo_open else '>='} {fmt_number(s.lo)}"
    left, right = "(" if s.lo_open else "[", ")" if s.hi_open else "]"
    return f"{left}{fmt_number(s.lo)}, {fmt_number(s.hi)}{right}"


def _paper_cell(s: ParamSpec) -> str:
    if s.paper is None:
        return "–"
    return f"{fmt_number(s.paper)} ({s.paper_source})"


def action_table_markdown() -> str:
    """The action parameters as the Markdown table of docs/envs.md (Action Space)."""
    lines = [
        "| name | config key | min | max | scale | unit | paper | meaning |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in param_specs():
        if s.action is None:
            continue
        lines.append(
            f"| {s.name} | `{s.key}` | {fmt_number(s.action.lo)} | {fmt_number(s.action.hi)} "
            f"| {s.action.scale} | {fmt_unit(s.unit)} | {_paper_cell(s)} | {s.description} |"
        )
    return "\n".join(lines)


def param_table_markdown() -> str:
    """Every run-time parameter as the Markdown table of docs/config.md."""
    lines = [
        "| key | default | unit | allowed | action range | paper | meaning |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in param_specs():
        if s.kind == "bool" and s.default is not None:
            default = str(int(s.default))
        else:
            default = fmt_number(s.default)
        action = (
            "–"
            if s.action is None
            else f"[{fmt_number(s.action.lo)}, {fmt_number(s.action.hi)}] {s.action.scale}"
        )
        lines.append(
            f"| `{s.key}` | {default} | {fmt_unit(s.unit)} | {_allowed_cell(s)} | {action} "
            f"| {_paper_cell(s)} | {s.description} |"
        )
    return "\n".join(lines)


def print_tables() -> None:
    """Print the documentation's two tables (docs/envs.md and docs/config.md take them as
    printed; ``tests/test_param_specs.py`` checks that they do)."""
    print("Action parameters (docs/envs.md, Action Space):\n")
    print(action_table_markdown())
    print("\nRun-time parameters (docs/config.md, Per-robot parameters at run time):\n")
    print(param_table_markdown())
