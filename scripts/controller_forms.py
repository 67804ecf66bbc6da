"""Tabulate the joint laws' forms on the default scenario (docs/model.md §6.6).

Runs ``usr_gym.simulate`` on the default scenario (dynamic triggering, FTESO, composite
disturbance, Table 3 case 1) for 53.745 s (Table 7's 53,745 time-triggered iterations at
dt = 1 ms) for every joint-law option: the proposed law under both exponent forms of
Eq. 30/34/36 and two values of ``controller.upsilon``, reference 1 under the derived and both
printed forms of Eq. 45, reference 2 under the derived and printed Eq. 48, and the PD law.
Prints a Markdown table of the path RMSE of e_s, the settling time, the joint tracking RMSE,
the patch share (time share of joint torques computed inside the law's singularity patch or
guard), the RMS joint torque and whether the robot diverged.

``--errors`` prints instead the distribution of the proposed law's joint errors
``abs(zhat_1 - phi_d)`` after 5 s (the quantity the patch test ``abs(e) < upsilon`` sees) and
the slope ``h'`` of both exponent forms at those scales; ``--stability`` runs the proposed law
under every observer, trigger, boundary-layer and disturbance option for both exponent forms
and prints one line per run.

    .venv/bin/python scripts/controller_forms.py
    .venv/bin/python scripts/controller_forms.py --duration 20
    .venv/bin/python scripts/controller_forms.py --errors --upsilon 0.01
    .venv/bin/python scripts/controller_forms.py --stability
"""

from __future__ import annotations

import argparse
import itertools
from typing import Any

import numpy as np

import usr_gym

ROWS: list[tuple[str, dict[str, Any]]] = [
    ("fixed_time, lemma4, upsilon 3e-5 (default)", {"kind": "fixed_time"}),
    ("fixed_time, lemma4, upsilon 0.01", {"kind": "fixed_time", "upsilon": 0.01}),
    ("fixed_time, printed, upsilon 3e-5", {"kind": "fixed_time", "exponent_form": "printed"}),
    (
        "fixed_time, printed, upsilon 0.01",
        {"kind": "fixed_time", "exponent_form": "printed", "upsilon": 0.01},
    ),
    ("ref1, derived (default)", {"kind": "ref1"}),
    ("ref1, printed", {"kind": "ref1", "ref1": {"form": "printed"}}),
    ("ref1, printed_minus_dhat", {"kind": "ref1", "ref1": {"form": "printed_minus_dhat"}}),
    ("ref2, derived (default)", {"kind": "ref2"}),
    ("ref2, printed", {"kind": "ref2", "ref2": {"form": "printed"}}),
    ("pd", {"kind": "pd"}),
]


def surface_slope(r: float, printed: bool) -> float:
    """``F_2'(r)`` of the default surface gains by central differences (docs/model.md §6.1)."""
    g = usr_gym.validate_config({})["controller"]["surface"]
    a, b, l_1, l_2, q, k = g["a"], g["b"], g["l_1"], g["l_2"], g["q"], g["k"]
    lam = 5 * q - 2 / k  # the default lam_in_rule, r < 1

    def f(x: float) -> float:
        xi = a + (1 - a) * np.exp(-b * x)
        ea, eb = (2 * q - 1 / k, 2 * lam - 1 / k) if printed else (q, lam)
        return xi * (l_1 * x**ea + l_2 * x**eb) ** k

    h = 1e-6 * r
    return (f(r + h) - f(r - h)) / (2 * h)


def errors(duration: float, upsilon: float) -> None:
    run = usr_gym.simulate(
        {"controller": {"kind": "fixed_time", "upsilon": upsilon}}, duration=duration
    )
    late = run["t"] >= 5.0
    e = np.abs(run["zhat_1"] - run["phi_d"])[late].ravel()
    qs = [0.01, 0.1, 0.5, 0.9, 0.99]
    print("quantiles of abs(zhat_1 - phi_d) after 5 s (rad):")
    for q, v in zip(qs, np.quantile(e, qs), strict=True):
        print(f"  {100 * q:4.0f} %: {v:.2e}")
    for u in [1e-2, 1e-3, 1e-4, 3e-5, 1e-5]:
        print(
            f"  share below {u:.0e}: {np.mean(e < u):.3f}; h'({u:.0e}) lemma4 "
            f"{surface_slope(u, False):.1f} 1/s, printed {surface_slope(u, True):.1f} 1/s"
        )
    print(f"  patch_share metric: {run['info']['metrics']['patch_share']:.3f}")


def stability(duration: float) -> None:
    for (form, ups), obs, trig, bl, dist in itertools.product(
        [("lemma4", 3e-5), ("lemma4", 0.01), ("printed", 3e-5)],
        ["fixed_time", "linear", "none"],
        ["time", "static", "dynamic"],
        [0.0, 0.01],
        ["composite", "none"],
    ):
        cfg = {
            "controller": {
                "kind": "fixed_time",
                "exponent_form": form,
                "upsilon": ups,
                "boundary_layer": bl,
            },
            "observer": {"kind": obs},
            "trigger": {"kind": trig},
            "disturbance": {"kind": dist},
        }
        run = usr_gym.simulate(cfg, duration=duration, record_every=1000)
        m = run["info"]["metrics"]
        print(
            f"{form} {ups:.0e} {obs:10s} {trig:7s} bl={bl:.2f} {dist:9s} "
            f"rmse_e_s {m['rmse_e_s']:.4f} settle {m['settling_time']:5.2f} "
            f"joint_rmse {m['joint_rmse']:.5f} torque_rms {m['torque_rms']:6.3f} "
            f"patch {m['patch_share']:.3f} diverged {run['info']['diverged']}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=53.745, help="s (default 53.745)")
    ap.add_argument("--errors", action="store_true", help="joint-error distribution")
    ap.add_argument("--upsilon", type=float, default=0.01, help="rad, for --errors")
    ap.add_argument("--stability", action="store_true", help="every option of the law")
    args = ap.parse_args()
    if args.errors:
        errors(args.duration, args.upsilon)
        return
    if args.stability:
        stability(args.duration)
        return
    print(
        "| law | rmse_e_s (m) | settling_time (s) | joint_rmse (rad) | patch_share "
        "| torque_rms (N·m) | diverged |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, ctrl in ROWS:
        run = usr_gym.simulate({"controller": ctrl}, duration=args.duration, record_every=1000)
        m = run["info"]["metrics"]
        print(
            f"| {name} | {m['rmse_e_s']:.4f} | {m['settling_time']:.2f} | "
            f"{m['joint_rmse']:.5f} | {m['patch_share']:.3f} | {m['torque_rms']:.2f} | "
            f"{run['info']['diverged']} |"
        )


if __name__ == "__main__":
    main()
