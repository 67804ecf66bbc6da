"""Measure the readings of Eq. 43 (``trigger.eta_sign``) and of the observer between events
(``trigger.observer_update``) on the default scenario, through ``usr_gym.simulate``.

Prints two markdown tables (the ones in docs/model.md §5 and §7):

- ``eta``: time / static / dynamic triggering under each sign reading of (43): events, control
  evaluations, path RMSE, joint tracking RMSE, disturbance- and joint-rate-estimate RMSE;
- ``observer``: FTESO and linear ESO under each ``observer_update`` reading and trigger kind.

Estimate errors: ``obs_err_d`` / ``obs_err_vphi`` are the Rust metrics (every joint, every step of
the run); "steady" is the RMS of ``d - zhat_3`` over every joint and step with ``t >= 1`` s (as
``usr_gym/reproduce/observer.py`` computes it). The default disturbance is the composite one.

    .venv/bin/python scripts/measure_trigger_readings.py            # both tables, 53.745 s
    .venv/bin/python scripts/measure_trigger_readings.py --table eta --duration 20
"""

from __future__ import annotations

import argparse

import numpy as np

import usr_gym

T_STEADY = 1.0

#: literal-reading gains that halve the static events on the gait (docs/model.md §7)
LITERAL_TUNED = {"mu_1": 23.25, "mu_2": 1.0, "k_1": 1.0}


def run(cfg: dict, duration: float) -> dict[str, float]:
    """One run; returns the table's numbers."""
    r = usr_gym.simulate(cfg, duration=duration)
    info = r["info"]
    m = info["metrics"]
    w = r["t"] >= T_STEADY
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    return {
        "events": info["events"],
        "evaluations": info["evaluations"],
        "diverged": info["diverged"],
        "rmse_e_s": m["rmse_e_s"],
        "joint_rmse": m["joint_rmse"],
        "obs_err_d": m["obs_err_d"],
        "obs_err_vphi": m["obs_err_vphi"],
        "d_err_steady": rms(r["d"][w] - r["zhat_3"][w]),
        "vphi_err_steady": rms(r["v_phi"][w] - r["zhat_2"][w]),
        "rms_d": rms(r["d"][w]),
    }


def eta_table(duration: float) -> None:
    rows = [
        ("time", "–", {"kind": "time"}),
        ("static", "–", {"kind": "static"}),
        ("dynamic", "girard", {"kind": "dynamic", "eta_sign": "girard"}),
        ("dynamic", "literal", {"kind": "dynamic", "eta_sign": "literal"}),
        (
            "dynamic",
            "literal, mu_1 = 23.25, mu_2 = 1, k_1 = 1",
            {"kind": "dynamic", "eta_sign": "literal", **LITERAL_TUNED},
        ),
    ]
    print(f"Eq. 43 readings, default scenario, {duration:g} s")
    print()
    print(
        "| trigger | eta_sign | events | control evaluations | path RMSE e_s (m) | "
        "joint RMSE (rad) | d-estimate RMSE (rad/s^2) | d-estimate RMSE, t >= 1 s | "
        "phi'-estimate RMSE (rad/s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for kind, sign, trig in rows:
        v = run({"trigger": trig}, duration)
        print(
            f"| {kind} | {sign} | {v['events']} | {v['evaluations']} | {v['rmse_e_s']:.4f} | "
            f"{v['joint_rmse']:.2e} | {v['obs_err_d']:.3f} | {v['d_err_steady']:.3f} | "
            f"{v['obs_err_vphi']:.2e} |" + (" diverged |" if v["diverged"] else "")
        )
    print()


def observer_table(duration: float) -> None:
    print(f"Observer between events, default scenario (composite disturbance), {duration:g} s")
    print()
    print(
        "| observer | observer_update | trigger | events | d-estimate RMSE (rad/s^2) | "
        "d-estimate RMSE, t >= 1 s | phi'-estimate RMSE (rad/s) | phi'-estimate RMSE, "
        "t >= 1 s | path RMSE e_s (m) | joint RMSE (rad) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    rms_d = None
    for obs in ("fixed_time", "linear"):
        for upd in ("zoh", "output_predictor"):
            for kind in ("time", "static", "dynamic"):
                cfg = {
                    "observer": {"kind": obs},
                    "trigger": {"kind": kind, "observer_update": upd},
                }
                v = run(cfg, duration)
                rms_d = v["rms_d"]
                name = "FTESO" if obs == "fixed_time" else "linear ESO"
                print(
                    f"| {name} | {upd} | {kind} | {v['events']} | {v['obs_err_d']:.3f} | "
                    f"{v['d_err_steady']:.3f} | {v['obs_err_vphi']:.2e} | "
                    f"{v['vphi_err_steady']:.2e} | {v['rmse_e_s']:.4f} | "
                    f"{v['joint_rmse']:.2e} |" + (" diverged |" if v["diverged"] else "")
                )
    print()
    print(f"RMS of the true d, t >= {T_STEADY:g} s (last run): {rms_d:.3f} rad/s^2")
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=53.745, help="s (default 53.745)")
    ap.add_argument("--table", choices=("eta", "observer", "both"), default="both")
    a = ap.parse_args()
    if a.table in ("eta", "both"):
        eta_table(a.duration)
    if a.table in ("observer", "both"):
        observer_table(a.duration)


if __name__ == "__main__":
    main()
