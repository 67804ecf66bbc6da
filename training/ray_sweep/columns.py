"""The metrics each mode reports, their units, and the PPO hyperparameters a sweep varies."""

from __future__ import annotations

# core metrics reported per trial (mean and std over the robots)
PARAM_METRICS: tuple[str, ...] = (
    "mean_v_t",
    "speed_along_path",
    "rmse_e_s",
    "max_e_s",
    "head_swing_rms",
    "head_swing_amp",
    "torque_rms",
    "joint_rmse",
    "events",
    "event_rate",
)
UNITS = {
    "mean_v_t": "m/s",
    "speed_along_path": "m/s",
    "rmse_e_s": "m",
    "max_e_s": "m",
    "head_swing_rms": "rad",
    "head_swing_amp": "rad",
    "torque_rms": "N·m",
    "joint_rmse": "rad",
    "events": "count",
    "event_rate": "1/s",
}
# held-out evaluation metrics of the PPO mode
PPO_METRICS: tuple[str, ...] = (
    "return",
    "rmse_e_s",
    "speed_along_path",
    "head_swing_rms",
    "events",
    "torque_rms",
)
PPO_HPARAMS = ("lr", "ent_coef", "clip_range", "gamma", "n_epochs")
