"""The PD workload written as a plain numpy program: the anchor a user would otherwise write.

K robots are simulated at once with arrays whose first axis is the robot (state ``(K, 2N+4)``,
joint vectors ``(K, N-1)``); every step is a handful of whole-batch numpy operations, and the
only Python loop is the one over time steps. It is exactly the workload of
:data:`usr_gym.bench.PD_CONFIG` in the Rust core
(``rust/usr_core/src/sim/robot/step.rs`` ``Robot::step`` with the PD controller, the true state
fed to it, time triggering and no disturbance):

1. reference (Eq. 2, 27, 28) at the integrated gait phase ``psi`` of time ``t``:
   ``phi_d = W (alpha sin(psi + j beta) + phi_0)``, ``phi_d' = W alpha omega cos(.)``,
   ``phi_d'' = -W alpha omega^2 sin(.)``, with the head suppression weights
   ``W_j = Omega(n - j) = 1 - exp(-exp(varsigma (n - j - kappa)))`` (model joint ``j``, 0-based,
   ``n = N - 1``; ``gait.rs``);
2. the feedback-linearising PD law evaluated every step on the true state
   (``controller/pd.rs`` and ``controller.rs`` ``cancel_terms``):
   ``U = m (phi_d'' - k_d (v_phi - phi_d') - k_p (phi - phi_d)) + c_n v_phi - c_p v_t (A D^T) phi``,
   ``u = (D D^T)^-1 U``;
3. one classical RK4 step of Eq. 1 (``model.rs`` ``rhs_inner`` and ``rk4_step``) with ``u``
   held over the step;
4. ``psi <- (psi + omega dt) mod 2 pi``.

Linear algebra: ``A D^T`` (tridiagonal: 0 on the diagonal, -1 below, +1 above) and ``D D^T``
(2 on the diagonal, -1 beside it) are tiny ``(n, n)`` matrices, so the idiomatic numpy form is a
batched matrix product with precomputed dense matrices: ``phi @ (A D^T)^T``, ``u @ D D^T``, the
solve as a product with the precomputed inverse ``(D D^T)^-1`` (a ``(K, n) @ (n, n)`` BLAS call;
a Thomas sweep vectorised over robots would need a Python loop over the ``n`` joints), and the
``phi^T (A Dbar) v_phi`` term as ``sum(phi * (v_phi @ ((A D^T)(D D^T)^-1)^T))``. The Rust core
uses the O(n) tridiagonal forms instead; the results agree to rounding (``tests/test_bench.py``
checks the trajectories against the core).

Not done here, but done by the Rust core at every step of the same workload: path projection and
guidance (the heading law is off, so ``phi_0`` is fixed and the guidance output is not needed for
the dynamics), the trigger bookkeeping, divergence checks and the metrics window. The measured
speed ratio Rust/numpy is therefore conservative (numpy does less work).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["NumpyPdBatch", "check_pd_workload"]

TAU = 2.0 * math.pi

# Table 3 initial cases: (px, py, vx, vy, theta); see rust/usr_core/src/sim/config.rs
_INITIAL_CASES = {
    1: (-0.5, 0.3, 0.1, -0.1, 0.0),
    2: (0.5, 0.3, -0.1, -0.1, math.pi),
    3: (-0.5, -0.3, 0.1, 0.1, math.pi / 4),
}


def check_pd_workload(cfg: Mapping[str, Any]) -> None:
    """Raise ValueError unless ``cfg`` (a full, validated config) is a PD workload this module
    reproduces: PD law on the true state, time triggering, no disturbance, heading off, no
    torque limit, no joint failure."""
    want = {
        ("controller", "kind"): "pd",
        ("observer", "kind"): "none",
        ("disturbance", "kind"): "none",
        ("trigger", "kind"): "time",
        ("heading", "kind"): "off",
        ("controller", "torque_limit"): 0.0,
        ("faults", "joint_failure"): "none",
    }
    for (section, key), value in want.items():
        got = cfg[section][key]
        if got != value:
            raise ValueError(
                f"{section}.{key} must be {value!r} for the numpy PD anchor, got {got!r}"
            )


class NumpyPdBatch:
    """K robots of the PD workload, stepped with numpy.

    Args:
        config: a full configuration dict (every key present, e.g. from
            :func:`usr_gym.validate_config`); it must describe the PD workload
            (:func:`check_pd_workload`).
        num_envs: number of robots K; all start at the configured initial state.
    """

    def __init__(self, config: Mapping[str, Any], num_envs: int = 1) -> None:
        check_pd_workload(config)
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        rob, gait, sup = config["robot"], config["gait"], config["suppression"]
        ctl, cur = config["controller"], config["current"]
        self.num_envs = k = int(num_envs)
        self.n_links = nl = int(rob["n_links"])
        self.n = n = nl - 1
        self.dt = float(config["dt"])

        # --- model constants (Eq. 1)
        m, c_t, c_n, l_half = rob["m"], rob["c_t"], rob["c_n"], rob["l"]
        c_p = (c_n - c_t) / (2.0 * l_half)
        self.m, self.c_n, self.c_p = m, c_n, c_p
        self.cn_m, self.cp_m, self.inv_m, self.ct_m = c_n / m, c_p / m, 1.0 / m, c_t / m
        self.lambda_1 = rob["lambda_1"]
        self.l2_n = rob["lambda_2"] / n
        self.g = 2.0 * c_p / (nl * m)
        self.cp_nm = c_p / (nl * m)
        self.u_x, self.u_y = cur["u_x"], cur["u_y"]

        # --- matrices: A D^T (0 diag, -1 below, +1 above), D D^T (2 diag, -1 beside), inverse
        adt = np.eye(n, k=1) - np.eye(n, k=-1)
        ddt = 2.0 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
        ddt_inv = np.linalg.inv(ddt)
        self.adt_t = np.ascontiguousarray(adt.T)  # row vectors: (x @ adt.T)_i = (A D^T x)_i
        self.ddt = ddt  # symmetric
        self.ddt_inv = ddt_inv  # symmetric
        self.adbar_t = np.ascontiguousarray((adt @ ddt_inv).T)  # phi^T (A Dbar) v = phi.(M v)

        # --- gait and suppression (Eq. 2, 27, 28)
        self.alpha, self.omega, self.beta = gait["alpha"], gait["omega"], gait["beta"]
        i_from_head = (n - np.arange(n)).astype(float)
        if sup["enabled"]:
            w = 1.0 - np.exp(-np.exp(sup["varsigma"] * (i_from_head - sup["kappa"])))
        else:
            w = np.ones(n)
        self.weights = w
        self.suppress_offset = bool(sup["suppress_offset"])
        self.phi_0 = float(config["heading"]["phi_0"])
        self.j_beta = np.arange(n) * self.beta
        self.w_alpha = w * self.alpha
        self.w_alpha_omega = self.w_alpha * self.omega
        self.w_alpha_omega2 = -self.w_alpha_omega * self.omega

        # --- PD gains
        self.kp, self.kd = ctl["kp"], ctl["kd"]

        # --- initial state (model.rs initial_state): joints straight and at rest
        ini = config["initial"]
        case = int(ini["case"])
        if case == 0:
            px, py, vx, vy, theta = ini["px"], ini["py"], ini["vx"], ini["vy"], ini["theta"]
        else:
            px, py, vx, vy, theta = _INITIAL_CASES[case]
        self.x = np.zeros((k, 2 * n + 6))
        s, c = math.sin(theta), math.cos(theta)
        rx, ry = vx - self.u_x, vy - self.u_y
        self.x[:, n] = theta
        self.x[:, n + 1] = px
        self.x[:, n + 2] = py
        self.x[:, 2 * n + 4] = c * rx + s * ry
        self.x[:, 2 * n + 5] = -s * rx + c * ry
        self.psi = np.zeros(k)
        self.t = 0.0
        self.u = np.zeros((k, n))

    # ------------------------------------------------------------------ the model, Eq. 1
    def rhs(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Time derivative of the batch state ``x`` (K, 2N+4) under the joint torques ``u``."""
        n = self.n
        phi = x[:, :n]
        theta = x[:, n]
        vphi = x[:, n + 3 : 2 * n + 3]
        vth, vt, vn = x[:, 2 * n + 3], x[:, 2 * n + 4], x[:, 2 * n + 5]
        dx = np.empty_like(x)
        dx[:, :n] = vphi
        dx[:, n] = vth
        sn, cs = np.sin(theta), np.cos(theta)
        dx[:, n + 1] = vt * cs - vn * sn + self.u_x
        dx[:, n + 2] = vt * sn + vn * cs + self.u_y
        dx[:, n + 3 : 2 * n + 3] = (
            -self.cn_m * vphi
            + (self.cp_m * vt)[:, None] * (phi @ self.adt_t)
            + self.inv_m * (u @ self.ddt)
        )
        esum = phi.sum(axis=1)
        quad = np.einsum("kj,kj->k", phi, vphi @ self.adbar_t)
        dx[:, 2 * n + 3] = -self.lambda_1 * vth + self.l2_n * vt * esum
        dx[:, 2 * n + 4] = -self.ct_m * vt + self.g * vn * esum - self.cp_nm * quad
        dx[:, 2 * n + 5] = -self.cn_m * vn + self.g * vt * esum
        return dx

    def rk4(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One classical RK4 step of length ``dt`` with ``u`` held over the step."""
        h = self.dt
        k1 = self.rhs(x, u)
        k2 = self.rhs(x + 0.5 * h * k1, u)
        k3 = self.rhs(x + 0.5 * h * k2, u)
        k4 = self.rhs(x + h * k3, u)
        return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    # ------------------------------------------------------------------ gait and controller
    def reference(self, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``phi_d, phi_d', phi_d''`` (K, n) at the gait phases ``psi`` (K,)."""
        arg = psi[:, None] + self.j_beta
        s, c = np.sin(arg), np.cos(arg)
        if self.suppress_offset:
            pd = self.weights * (self.alpha * s + self.phi_0)
        else:
            pd = self.w_alpha * s + self.phi_0
        return pd, self.w_alpha_omega * c, self.w_alpha_omega2 * s

    def control(self, x: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """PD joint torques ``u`` (K, n) for the true state ``x``."""
        n = self.n
        phi = x[:, :n]
        vphi = x[:, n + 3 : 2 * n + 3]
        vt = x[:, 2 * n + 4]
        pd, pd_dot, pd_ddot = self.reference(psi)
        big_u = self.m * (pd_ddot - self.kd * (vphi - pd_dot) - self.kp * (phi - pd)) + (
            self.c_n * vphi - (self.c_p * vt)[:, None] * (phi @ self.adt_t)
        )
        return big_u @ self.ddt_inv

    # ------------------------------------------------------------------ stepping
    def step(self, n_steps: int = 1) -> None:
        """Advance every robot by ``n_steps`` steps of ``dt``."""
        x, psi = self.x, self.psi
        dpsi = self.omega * self.dt
        u = self.u
        for _ in range(n_steps):
            u = self.control(x, psi)
            x = self.rk4(x, u)
            psi = np.remainder(psi + dpsi, TAU)
        self.x, self.psi, self.u = x, psi, u
        self.t += n_steps * self.dt

    def state(self) -> dict[str, np.ndarray]:
        """Copies of the state, named as in :meth:`usr_gym.BatchSimulator.state`."""
        n, x = self.n, self.x
        return {
            "phi": x[:, :n].copy(),
            "theta": x[:, n].copy(),
            "px": x[:, n + 1].copy(),
            "py": x[:, n + 2].copy(),
            "v_phi": x[:, n + 3 : 2 * n + 3].copy(),
            "v_theta": x[:, 2 * n + 3].copy(),
            "v_t": x[:, 2 * n + 4].copy(),
            "v_n": x[:, 2 * n + 5].copy(),
            "u": self.u.copy(),
            "psi": self.psi.copy(),
        }
