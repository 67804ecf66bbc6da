"""Lemma 4 (Eq. 15-16): measured settling time against the bounds (16), (7) and (9).

For each parameter set and both readings of the inner exponent (``lam_in = 5q - 2/k``, the
project default, and ``lam_in = q``), ``_core.lemma4_settling`` gives the exact settling time
``T(z0) = integral_0^|z0| dr / F(r)`` (quadrature) for ``z0`` log-spaced from 1e-6 to 1e6, and
``_core.fixed_time_bounds`` gives (16), the provable bound
``1/((l_1+l_2)^k (pk-1)) + 1/(l_1^k (1-qk))``, and Lemma 2's (7) and Lemma 3's (9) under the
mapping of docs/model.md §4. ``T`` increases with ``|z0|``, so the worst case is
``T(1e6)``; a fixed-time bound must exceed it.

Parameter sets: the controller's surface/reaching gains (RECONSTRUCTION §4's example), a set
with ``a = 1`` (``xi = 1``) and ``k = 1`` where (16) fails analytically under ``lam_in = q``,
two further sets from the grid of docs/model.md §4, and the FTESO's third channel.
(The FTESO's first channel, ``q k = 0.95``, is left out: the Rust quadrature's tail below
1e-12 then reaches ``exp(-800)``, which underflows, and it returns NaN.)
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from usr_gym import _core

from . import figures as F
from .common import Context, Settings, Table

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
RULES = ("5q-2/k", "q")


def cost(s: Settings) -> float:
    """Estimated core-seconds."""
    return 0.02 * len(SETS) * len(RULES) * s.lemma4_points / 13


def report(ctx: Context) -> None:
    """Write the Lemma 4 table and figure."""
    s = ctx.settings
    z0 = np.logspace(-6, 6, s.lemma4_points)
    rows: list[list[Any]] = []
    curves: dict[tuple[int, str], tuple[np.ndarray, np.ndarray, dict[str, float]]] = {}
    used: list[dict[str, Any]] = []
    for si, (name, g) in enumerate(SETS):
        for rule in RULES:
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
        "example_eq16": rows[0][5],
    }

    fig, ax = F.figure(2, 3, (16, 8.5))
    for si, (name, _) in enumerate(SETS):
        a = ax.ravel()[si]
        for ri, rule in enumerate(RULES):
            zz, tt, b = curves[(si, rule)]
            a.semilogx(
                zz, tt, "-", color=F.COLORS[ri], lw=1.4, label=f"measured T, lam_in = {rule}"
            )
        b = curves[(si, RULES[0])][2]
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
    ax.ravel()[-1].axis("off")
    F.save(ctx, fig, "lemma4_settling", "Lemma 4: settling time of (15) against (16), (7), (9)")
