"""Lemma 4 (Eq. 15-16): measured settling time against the bounds (16), (7) and (9), under
each reading of the garbled inner exponent.

The inner exponent ``lam_in`` (used inside the unit ball) prints as ``5q - 4k`` in Lemma 4 and
as ``5q - 2/k`` in the observer and the surface; ``lam_in = q`` is the third reading
(RECONSTRUCTION §4). ``5q - 4k`` is positive only where ``q > 0.8 k``, so each reading is tested
on its own admissible sets: a set with ``lam_in <= 0`` under a reading is not a Lemma 4 system
under that reading and is left out of that reading's rows.

For each parameter set and reading, ``_core.lemma4_settling`` gives the exact settling time
``T(z0) = integral_0^|z0| dr / F(r)`` (quadrature) for ``z0`` log-spaced from 1e-6 to 1e6, and
``_core.fixed_time_bounds`` gives (16), the provable bound
``1/((l_1+l_2)^k (pk-1)) + 1/(l_1^k (1-qk))``, and Lemma 2's (7) and Lemma 3's (9) under the
mapping of docs/model.md §4. ``T`` increases with ``|z0|``, so the worst case is
``T(1e6)``; a fixed-time bound must exceed it.

Named parameter sets (table ``lemma4_settling``, figure): the controller's surface/reaching
gains (RECONSTRUCTION §4's example), a set with ``a = 1`` (``xi = 1``) and ``k = 1`` where (16)
fails analytically under ``lam_in = q``, two further sets of the grid, two sets inside
``5q - 4k``'s admissible region, and the FTESO's third channel. (The FTESO's first channel,
``q k = 0.95``, is left out: the Rust quadrature's tail below 1e-12 then reaches
``exp(-800)``, which underflows, and it returns NaN.)

Grid (table ``lemma4_grid``): ``a`` in {1, 1.5, 3}; ``b, c, l_1, l_2`` in {0.5, 1, 2} (in
``--quick`` runs {0.5, 2}); ``(p, q, k)`` from :data:`TRIPLES`, each reading on the triples
where its ``lam_in > 0``: 972 sets under ``5q - 4k`` (its four triples), 1944 under the others.
"""

from __future__ import annotations

import itertools
import json
from typing import Any

import numpy as np

from usr_gym import _core

from . import figures as F
from .common import Context, Settings, Table, pct

#: (name, gains without the lam_in rule)
SETS: tuple[tuple[str, dict[str, float]], ...] = (
    (
        "controller (a=1.5, l=2/1, p=1.2, q=0.6, k=1.2)",
        {"a": 1.5, "b": 1.0, "c": 1.0, "l_1": 2.0, "l_2": 1.0, "p": 1.2, "q": 0.6, "k": 1.2},
    ),
    (
        "xi = 1 (a=1, l=2/1, p=2, q=0.8, k=1)",
        {"a": 1.0, "b": 1.0, "c": 1.0, "l_1": 2.0, "l_2": 1.0, "p": 2.0, "q": 0.8, "k": 1.0},
    ),
    (
        "a=3, b=0.5, c=2, l=1/2, p=2, q=0.8, k=1",
        {"a": 3.0, "b": 0.5, "c": 2.0, "l_1": 1.0, "l_2": 2.0, "p": 2.0, "q": 0.8, "k": 1.0},
    ),
    (
        "a=1.5, b=2, c=0.5, l=0.5/0.5, p=0.8, q=0.3, k=2",
        {"a": 1.5, "b": 2.0, "c": 0.5, "l_1": 0.5, "l_2": 0.5, "p": 0.8, "q": 0.3, "k": 2.0},
    ),
    (
        "FTESO channel 3 (a=1.5, l=27000/27000, p=1.3, q=0.85, k=1)",
        {
            "a": 1.5,
            "b": 1.0,
            "c": 1.0,
            "l_1": 27000.0,
            "l_2": 27000.0,
            "p": 1.3,
            "q": 0.85,
            "k": 1.0,
        },
    ),
)
SETS += (
    (
        "inside 5q-4k's region (a=1.5, l=2/1, p=1.5, q=0.9, k=1)",
        {"a": 1.5, "b": 1.0, "c": 1.0, "l_1": 2.0, "l_2": 1.0, "p": 1.5, "q": 0.9, "k": 1.0},
    ),
    (
        "inside 5q-4k's region (a=1, l=1/1, p=2, q=0.85, k=1.05)",
        {"a": 1.0, "b": 1.0, "c": 1.0, "l_1": 1.0, "l_2": 1.0, "p": 2.0, "q": 0.85, "k": 1.05},
    ),
)
#: the readings of the inner exponent, in the order of the text: Lemma 4's own, the observer's
#: and surface's, and the plain one
RULES = ("5q-4k", "5q-2/k", "q")
#: (p, q, k) triples of the grid: the first four are admissible under 5q-2/k and q only, the
#: last four under all three readings (q > 0.8 k)
TRIPLES: tuple[tuple[float, float, float], ...] = (
    (1.2, 0.6, 1.2),
    (1.5, 0.5, 1.0),
    (2.0, 0.8, 1.0),
    (0.8, 0.3, 2.0),
    (1.5, 0.85, 1.0),
    (2.0, 0.9, 1.0),
    (1.2, 0.9, 1.05),
    (1.5, 0.9, 1.1),
)


def lam_in(rule: str, q: float, k: float) -> float:
    """The inner exponent under a reading (docs/model.md §4)."""
    if rule == "5q-4k":
        return 5 * q - 4 * k
    if rule == "5q-2/k":
        return 5 * q - 2 / k
    if rule == "q":
        return q
    raise ValueError(f"lam_in_rule must be one of {RULES}, got {rule!r}")


def grid(quick: bool) -> list[dict[str, float]]:
    """The grid's parameter sets (without the reading)."""
    vals = (0.5, 2.0) if quick else (0.5, 1.0, 2.0)
    out = []
    for p, q, k in TRIPLES:
        for a, b, c, l1, l2 in itertools.product((1.0, 1.5, 3.0), vals, vals, vals, vals):
            out.append({"a": a, "b": b, "c": c, "l_1": l1, "l_2": l2, "p": p, "q": q, "k": k})
    return out


def cost(s: Settings) -> float:
    """Estimated core-seconds."""
    named = 0.02 * len(SETS) * len(RULES) * s.lemma4_points / 13
    return named + 0.002 * len(grid(s.quick)) * len(RULES)


def _grid_rows(quick: bool) -> tuple[list[list[Any]], dict[str, dict[str, float]]]:
    """Per reading: how often the worst settling time exceeds (16), (7), (9), provable."""
    rows: list[list[Any]] = []
    out: dict[str, dict[str, float]] = {}
    for rule in RULES:
        worst_over: dict[str, list[float]] = {"eq16": [], "eq7": [], "eq9": [], "provable": []}
        for g in grid(quick):
            if lam_in(rule, g["q"], g["k"]) <= 0:
                continue
            gj = json.dumps(dict(g, lam_in_rule=rule, lam_in=1.0))
            b = dict(_core.fixed_time_bounds(gj))
            worst = float(_core.lemma4_settling(gj, [1e6])[0][1])
            for key, lst in worst_over.items():
                lst.append(worst / b[key])
        n = len(worst_over["eq16"])
        r16 = np.array(worst_over["eq16"])
        d = {
            "n": n,
            "fail16": int((r16 > 1).sum()),
            "max_ratio16": float(r16.max()),
            "fail7": int((np.array(worst_over["eq7"]) > 1).sum()),
            "fail9": int((np.array(worst_over["eq9"]) > 1).sum()),
            "fail_provable": int((np.array(worst_over["provable"]) > 1).sum()),
            "max_ratio_provable": float(max(worst_over["provable"])),
        }
        out[rule] = d
        rows.append(
            [
                rule,
                n,
                d["fail16"],
                pct(d["fail16"], n),
                d["max_ratio16"],
                d["fail7"],
                d["fail9"],
                d["fail_provable"],
                d["max_ratio_provable"],
            ]
        )
    return rows, out


def report(ctx: Context) -> None:
    """Write the Lemma 4 table and figure."""
    s = ctx.settings
    z0 = np.logspace(-6, 6, s.lemma4_points)
    rows: list[list[Any]] = []
    curves: dict[tuple[int, str], tuple[np.ndarray, np.ndarray, dict[str, float]]] = {}
    used: list[dict[str, Any]] = []
    for si, (name, g) in enumerate(SETS):
        for rule in RULES:
            if lam_in(rule, g["q"], g["k"]) <= 0:
                continue
            gains = dict(g, lam_in_rule=rule, lam_in=1.0)
            gj = json.dumps(gains)
            used.append(gains)
            b = dict(_core.fixed_time_bounds(gj))
            st = _core.lemma4_settling(gj, [float(z) for z in z0])
            zz = np.array([p[0] for p in st])
            tt = np.array([p[1] for p in st])
            curves[(si, rule)] = (zz, tt, b)
            worst = float(tt.max())
            t1 = float(np.interp(0.0, np.log10(zz), tt))
            rows.append(
                [
                    name,
                    rule,
                    b["lam_in"],
                    t1,
                    worst,
                    b["eq16"],
                    b["eq7"],
                    b["eq9"],
                    b["provable"],
                    worst <= b["eq16"],
                    worst <= b["eq7"],
                    worst <= b["eq9"],
                    worst <= b["provable"],
                    worst / b["eq16"],
                ]
            )
    ctx.add_table(
        Table(
            "lemma4_settling",
            "Lemma 4: measured settling time of (15) vs the bounds (16), (7), (9)",
            [
                "parameter set",
                "lam_in rule",
                "lam_in",
                "T(z0 = 1) (s)",
                "worst T, z0 <= 1e6 (s)",
                "bound (16) (s)",
                "bound (7) (s)",
                "bound (9) (s)",
                "provable bound (s)",
                "T <= (16)",
                "T <= (7)",
                "T <= (9)",
                "T <= provable",
                "worst T / (16)",
            ],
            rows,
            notes=[
                f"z0: {len(z0)} points log-spaced in [1e-6, 1e6]; T by quadrature of dz/z' "
                "(usr_core::fixed_time::lemma4_settling_report).",
                "Lemma 2 (7): p1 = l_1, p2 = l_2, q1 = q, q2 = p, same k; Lemma 3 (9): "
                "p1 = l_1, p2 = l_2, q1 = p k, q2 = q k.",
            ],
        )
    )
    ctx.extra_params["lemma4_gains"] = used
    ctx.extra_params["lemma4_z0"] = z0.tolist()
    ctx.headline["lemma4"] = {
        "n": len(rows),
        "fail16": sum(1 for r in rows if not r[9]),
        "fail16_by_rule": {
            rule: sum(1 for r in rows if r[1] == rule and not r[9]) for rule in RULES
        },
        "fail7": sum(1 for r in rows if not r[10]),
        "fail9": sum(1 for r in rows if not r[11]),
        "fail_provable": sum(1 for r in rows if not r[12]),
        "example": {r[1]: r[4] for r in rows if r[0] == SETS[0][0]},
        "example_eq16": next(r[5] for r in rows if r[0] == SETS[0][0]),
    }
    grid_rows, by_rule = _grid_rows(s.quick)
    ctx.add_table(
        Table(
            "lemma4_grid",
            "Lemma 4 on a grid: how often the measured worst settling time exceeds each bound",
            [
                "lam_in rule",
                "admissible sets",
                "worst T > (16)",
                "worst T > (16) (%)",
                "max worst T / (16)",
                "worst T > (7)",
                "worst T > (9)",
                "worst T > provable",
                "max worst T / provable",
            ],
            grid_rows,
            notes=[
                "Grid: a in {1, 1.5, 3}; b, c, l_1, l_2 in "
                + ("{0.5, 2}" if s.quick else "{0.5, 1, 2}")
                + "; (p, q, k) in "
                + ", ".join(f"({p:g}, {q:g}, {k:g})" for p, q, k in TRIPLES)
                + "; each reading on the sets where its lam_in > 0. Worst T = T(z0 = 1e6).",
            ],
        )
    )
    ctx.headline["lemma4_grid"] = by_rule

    fig, ax = F.figure(3, 3, (16, 12))
    for si, (name, _) in enumerate(SETS):
        a = ax.ravel()[si]
        for ri, rule in enumerate(RULES):
            if (si, rule) not in curves:
                continue
            zz, tt, b = curves[(si, rule)]
            a.semilogx(
                zz, tt, "-", color=F.COLORS[ri], lw=1.4, label=f"measured T, lam_in = {rule}"
            )
        b = next(curves[(si, rule)][2] for rule in RULES if (si, rule) in curves)
        for key, style, lab in (
            ("eq16", "k--", "(16)"),
            ("eq7", "k-.", "(7)"),
            ("eq9", "k:", "(9)"),
            ("provable", "-", "provable"),
        ):
            a.axhline(
                b[key],
                color="0.4" if key == "provable" else "k",
                ls=style.lstrip("k") if key != "provable" else "-",
                lw=1.0,
                label=lab,
            )
        a.set_title(name, fontsize=8)
        a.set_xlabel("initial error |z0| (-)")
        a.set_ylabel("settling time (s)")
        a.grid(alpha=0.3)
        a.legend(fontsize=6)
    for a in ax.ravel()[len(SETS) :]:
        a.axis("off")
    F.save(ctx, fig, "lemma4_settling", "Lemma 4: settling time of (15) against (16), (7), (9)")
