"""Beyond the paper: a 2D version of its Webots camera test (Fig. 24-25).

The paper judges head suppression by how long three cylinders stay in the head camera's image.
Here: the same robot and controller as the suppression sweep (straight line along +x, start on
it at rest, proposed controller, composite disturbance, dynamic trigger), once with suppression
(``varsigma = kappa = 2``, the paper's Webots values) and once without, in one batch.

Targets (as in the paper: cylinders of diameter 0.2 m, 0.5 m apart, in front of the robot): a
row across the path at ``x = 7.0`` m, centres ``y = -0.5, 0, +0.5`` m, radius 0.1 m. The
robot's head starts about 5.7 m before the row and is still about 2 m before it at the end of
a 60 s run.

Camera: at the head link's centre (link N, the last of ``link_x, link_y``), looking along the
head link angle ``theta_N``. ``theta_N`` is computed from the link positions: the vector from
the centre of link N-1 to that of link N has the direction ``(theta_(N-1) + theta_N) / 2``
(sum of the two half-link vectors), so ``theta_N = atan2(dy, dx) - phi_(N-1) / 2`` with the
head joint ``phi_(N-1) = theta_(N-1) - theta_N``. A target counts as in view while any part of
its circular cross-section is inside the cone: distance at most the range (10 m) and
``|bearing - theta_N| <= half_angle + asin(r / distance)``. Half-angle 20 degrees (the primary
value), also 10 and 30 degrees.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import figures as F
from .common import Context, RunSpec, Settings, Table
from .suppression import sweep_config

TARGETS: tuple[tuple[float, float], ...] = ((7.0, -0.5), (7.0, 0.0), (7.0, 0.5))
TARGET_RADIUS = 0.1
HALF_ANGLES_DEG: tuple[float, ...] = (10.0, 20.0, 30.0)
PRIMARY_HALF_ANGLE_DEG = 20.0
RANGE = 10.0
LABELS = ["suppression", "no_suppression"]


def plan(s: Settings) -> list[RunSpec]:
    """One batch: with and without suppression."""
    return [
        RunSpec(
            name="viewcone",
            config=sweep_config(),
            duration=s.t_view,
            labels=LABELS,
            params={
                "suppression.enabled": [1.0, 0.0],
                "suppression.varsigma": [2.0, 2.0],
                "suppression.kappa": [2.0, 2.0],
            },
            record_dt=0.02,
            seed=s.seed,
            purpose="view-cone test (beyond the paper): head camera and three targets",
        )
    ]


def head_pose(ts: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera position (head link centre) and head link angle ``theta_N`` per sample."""
    lx, ly = ts["link_x"], ts["link_y"]
    bis = np.arctan2(ly[:, -1] - ly[:, -2], lx[:, -1] - lx[:, -2])
    return lx[:, -1], ly[:, -1], bis - 0.5 * ts["phi"][:, -1]


def bearings(ts: dict[str, np.ndarray]) -> np.ndarray:
    """Bearing of each target centre off the camera axis, rad, (samples, targets)."""
    cx, cy, th = head_pose(ts)
    out = np.zeros((len(cx), len(TARGETS)))
    for k, (tx, ty) in enumerate(TARGETS):
        out[:, k] = np.angle(np.exp(1j * (np.arctan2(ty - cy, tx - cx) - th)))
    return out


def in_view(ts: dict[str, np.ndarray], half_angle_deg: float) -> np.ndarray:
    """Boolean (samples, targets): target in the head camera's cone."""
    cx, cy, th = head_pose(ts)
    out = np.zeros((len(cx), len(TARGETS)), dtype=bool)
    half = math.radians(half_angle_deg)
    for k, (tx, ty) in enumerate(TARGETS):
        dx, dy = tx - cx, ty - cy
        dist = np.hypot(dx, dy)
        bearing = np.arctan2(dy, dx)
        rel = np.angle(np.exp(1j * (bearing - th)))
        ang_r = np.arcsin(np.clip(TARGET_RADIUS / np.maximum(dist, 1e-9), 0, 1))
        out[:, k] = (dist <= RANGE) & (np.abs(rel) <= half + ang_r)
    return out


def report(ctx: Context) -> None:
    """Write the view-cone table and Figs. 24-25."""
    r = ctx.results["viewcone"]
    rows: list[list[Any]] = []
    head: dict[str, Any] = {}
    check = 0.0
    # the faster robot gets closer to the row, where the outer targets are harder to keep in
    # view: also compare over the head-to-row distances both robots cover
    d_common = max(float((TARGETS[0][0] - head_pose(r.ts(lb))[0]).min()) for lb in LABELS)
    for lb in LABELS:
        ts = r.ts(lb)
        _, _, th = head_pose(ts)
        # consistency check against the recorded head angle relative to the path tangent
        err = np.abs(np.angle(np.exp(1j * (th - (ts["head_rel"] + ts["gamma"])))))
        check = max(check, float(err.max()))
        swing = float(np.std(ts["head_rel"]))
        b_mid = float(np.degrees(np.sqrt(np.mean(bearings(ts)[:, 1] ** 2))))
        near = TARGETS[0][0] - head_pose(ts)[0] >= d_common
        for ha in HALF_ANGLES_DEG:
            v = in_view(ts, ha)
            frac = v.mean(axis=0)
            frac_eq = float(v[near].mean()) if near.any() else float("nan")
            all_eq = float(v[near].all(axis=1).mean()) if near.any() else float("nan")
            rows.append(
                [
                    lb,
                    ha,
                    ha == PRIMARY_HALF_ANGLE_DEG,
                    *[float(f) for f in frac],
                    float(v.all(axis=1).mean()),
                    float(v.any(axis=1).mean()),
                    frac_eq,
                    all_eq,
                    swing,
                    b_mid,
                    r.m(lb)["mean_v_t"],
                ]
            )
            if ha == PRIMARY_HALF_ANGLE_DEG:
                head[lb] = {
                    "frac": frac.tolist(),
                    "all": float(v.all(axis=1).mean()),
                    "swing": swing,
                    "bearing_rms_deg": b_mid,
                    "frac_eq": frac_eq,
                    "all_eq": all_eq,
                }
    ctx.add_table(
        Table(
            "viewcone",
            "Beyond the paper: share of time each target is in the head camera's view",
            [
                "robot",
                "half-angle (deg)",
                "primary",
                *[f"target {k + 1} at ({x:g}, {y:g}) m" for k, (x, y) in enumerate(TARGETS)],
                "all three in view",
                "at least one in view",
                "mean share in view, equal distances",
                "all three in view, equal distances",
                "head angle std rel. path (rad)",
                "RMS bearing of target 2 off the camera axis (deg)",
                "mean v_t (m/s)",
            ],
            rows,
            notes=[
                f"Targets: radius {TARGET_RADIUS:g} m; camera range {RANGE:g} m; camera at the "
                "head link centre along the head link angle; run "
                f"{ctx.settings.t_view:g} s, sampled every 20 ms.",
                "Suppression: varsigma = kappa = 2. Straight-line path from the origin along "
                "+x, start on it at rest.",
                "Equal distances: only samples with the head at least "
                f"{d_common:.2f} m before the row (the closest distance both robots reach).",
                "Check: the head angle from the link positions matches the recorded head_rel + "
                f"gamma to {check:.1e} rad.",
            ],
        )
    )
    head["head_angle_check_rad"] = check
    head["d_common"] = d_common
    ctx.headline["viewcone"] = head
    _figures(ctx)


def _wedge(ax: Any, x: float, y: float, th: float, half: float, length: float, color: str) -> None:
    a = np.linspace(th - half, th + half, 20)
    xs = np.concatenate([[x], x + length * np.cos(a), [x]])
    ys = np.concatenate([[y], y + length * np.sin(a), [y]])
    ax.fill(xs, ys, color=color, alpha=0.12, lw=0)


def _figures(ctx: Context) -> None:
    r = ctx.results["viewcone"]
    half = math.radians(PRIMARY_HALF_ANGLE_DEG)
    fig = F.plt.figure(figsize=(14, 9), layout="constrained")
    gs = fig.add_gridspec(3, 2)
    for col, lb in enumerate(LABELS):
        ax = fig.add_subplot(gs[0, col])
        ts = r.ts(lb)
        cx, cy, th = head_pose(ts)
        c = F.COLORS[col]
        ax.axhline(0.0, color="k", ls="--", lw=0.8, label="desired path")
        n = len(ts["t"])
        for k in np.linspace(0, n - 1, 4).astype(int):
            _wedge(ax, cx[k], cy[k], th[k], half, TARGETS[0][0] - cx[k] + 0.5, c)
            F.draw_body(ax, ts["link_x"][k], ts["link_y"][k], c)
        for tx, ty in TARGETS:
            ax.add_patch(F.plt.Circle((tx, ty), TARGET_RADIUS, color="k"))
        ax.set_aspect("equal")
        ax.set_xlim(-1.6, TARGETS[0][0] + 0.8)
        ax.set_ylim(-1.6, 1.6)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(
            f"({'ab'[col]}) {lb.replace('_', ' ')}: bodies and 20-degree view cones", fontsize=9
        )
        ax.grid(alpha=0.3)
    ax = fig.add_subplot(gs[1, :])
    for col, lb in enumerate(LABELS):
        ts = r.ts(lb)
        v = in_view(ts, PRIMARY_HALF_ANGLE_DEG)
        for k in range(len(TARGETS)):
            y0 = col * (len(TARGETS) + 1) + k
            ax.fill_between(
                ts["t"], y0, y0 + 0.8 * v[:, k], step="post", color=F.COLORS[col], alpha=0.8, lw=0
            )
    ticks = [c * (len(TARGETS) + 1) + k + 0.4 for c in range(2) for k in range(len(TARGETS))]
    ax.set_yticks(
        ticks,
        [f"{lb.replace('_', ' ')}, target {k + 1}" for lb in LABELS for k in range(len(TARGETS))],
        fontsize=7,
    )
    ax.set_xlabel("t (s)")
    ax.set_title("(c) target in view (filled) at 20-degree half-angle", fontsize=9)
    ax = fig.add_subplot(gs[2, :])
    for col, lb in enumerate(LABELS):
        ts = r.ts(lb)
        ax.plot(
            ts["t"],
            np.degrees(ts["head_rel"]),
            color=F.COLORS[col],
            lw=0.9,
            label=lb.replace("_", " "),
        )
    ax.set_xlabel("t (s)")
    ax.set_ylabel("head link angle rel. path (deg)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    F.save(ctx, fig, "fig24_viewcone", "Beyond the paper (cf. Fig. 24): head camera view cone")

    fig, ax = F.figure(2, 1, (10, 5.5))
    n = r.ts(LABELS[0])["phi"].shape[1]
    for i in range(2):
        jm = n - 1 - i
        for col, lb in enumerate(LABELS):
            ts = r.ts(lb)
            ax[i, 0].plot(
                ts["t"], ts["phi"][:, jm], color=F.COLORS[col], lw=0.9, label=lb.replace("_", " ")
            )
        ax[i, 0].set_ylabel(f"joint {i + 1} from head (rad)")
        ax[i, 0].grid(alpha=0.3)
        ax[i, 0].legend(fontsize=8)
    ax[-1, 0].set_xlabel("t (s)")
    F.save(
        ctx,
        fig,
        "fig25_head_joints",
        "Cf. Fig. 25: the two head joints with and without suppression",
    )
