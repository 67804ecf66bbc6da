"""Floating-point operations per robot-step of the PD workload, and the machine's assumed peak.

Counted by reading the Rust core as it is written (``rust/usr_core/src/plant/model.rs``
``rk4_generic``, ``rhs_generic`` and ``RhsCoeffs::of``, ``gait.rs`` ``Gait::reference``,
``controller.rs`` ``Controller::compute`` with ``controller/pd.rs``, ``linalg.rs``, and the
phase update in ``sim/robot/step.rs`` ``Robot::step_finish``; the model is generic over one
robot and a pack, and the same count holds per lane of a pack on every SIMD path). The core
has two code paths, chosen by the top-level config key ``fast_math`` (default true): the
``(D D^T)^-1`` solve as a closed-form prefix/suffix sum or as a Thomas sweep, the gait's sines
by angle addition from two ``sin_cos`` or one libm ``sin_cos`` per joint, and the heading's
``sin_cos`` at the three later RK4 stages by angle addition of the small stage offset (Taylor
series) or by libm. Both paths are counted.

Rules: every add, sub, mul and div counts 1, and a fused multiply-add (``Real::mul_add`` on the
FMA SIMD paths) counts 2, so the count is the same on every path; a negation is free; an
integer-to-float conversion is free; a scalar product that does not change inside a loop over
joints is counted once (the compiler hoists it, e.g. ``cp_m * vt`` in ``cp_m * vt * a[j]``),
and identical subexpressions once (``nl * m``); operations that the code executes on zeros (the
boundary terms of the tridiagonal products, the disturbance terms ``k_v v_phi + k_x phi`` with
zero gains) are counted, because they are executed. ``n = N - 1`` joints, state length ``L = 2
n + 6``; ``S`` = one solve with ``D D^T``: ``4 n - 2`` (Thomas: forward ``(r_i + d_(i-1)) /
diag_i`` 2 n, back substitution 2 (n - 1)) or ``8 n`` (closed form: prefix sum 2 n, suffix pass
6 n).

The model's coefficients (``RhsCoeffs::of``, once per RK4 step): ``c_p = (c_n - c_t)/(2 l)`` 3,
``c_n/m``, ``c_p/m``, ``1/m``, ``c_t/m``, ``lambda_2/(N-1)`` 5, ``2 c_p/(N m)`` 3 and
``c_p/(N m)`` 1 (``N m`` shared): 12.

One right-hand side of Eq. 1 (``rhs_generic``; ``(D D^T) u`` is computed once per step by
``rk4_generic``, since ``u`` is held):

- kinematics ``px'``, ``py'``: 8 (the ``sin_cos`` of the stage heading comes from the RK4 step);
- ``(A D^T) phi`` (``adt_mul``, one sub per joint): n;
- ``1/(1 - k_a)`` 2, ``c_p/m v_t`` 1: 3;
- joint accelerations (undisturbed part 5, disturbance 4, ``/(1 - k_a)`` 2, ``d`` 2): 13 n;
- ``e^T phi``: n;
- ``(D D^T)^-1 v_phi``: S;
- ``phi^T (A D^T) w`` (``adt_quad``): 3 n;
- ``v_theta'``, ``v_t'``, ``v_n'``: 4 + 6 + 4;
- total: **18 n + 25 + S**.

RK4 (``rk4_generic``): the coefficients 12, ``(D D^T) u`` (``2 x_i - x_(i-1) - x_(i+1)``, 3 n), 4
right-hand sides, the three stage states ``x + c dt k`` (``2 L`` each plus 1 for ``0.5 dt``) and
the update ``x += dt/6 (k1 + 2 k2 + 2 k3 + k4)`` (``7 L + 1``): ``101 n + 192 + 4 S`` flops; the
heading's
sin_cos at the 4 stages: 4 libm sin_cos, or (fast) 1 sin_cos and 3 x 22 flops (the stage offset
1, ``delta^2`` 1, the Taylor series of ``sin delta`` 6 and ``cos delta`` 8, the angle addition
6).

Gait reference (``Gait::reference``, Eq. 28 with its two derivatives): per joint ``phi_d`` (3),
``phi_d'`` (3), ``phi_d''`` (4), plus the sine's argument ``psi + j beta`` (2) and one sin_cos
(libm path), or the angle-addition recurrence (6) after one sin_cos each of ``psi`` and ``beta``
(fast path): ``12 n`` flops and n sin_cos, or ``16 n`` flops and 2 sin_cos. Phase and time
update: ``psi + omega dt``, ``t + dt`` (3 flops) and one ``rem_euclid`` (an fmod).

PD law (``Controller::compute``): ``(A D^T) phi`` (n), ``k_p/k_d`` and ``c_p v_t`` (2), per
joint ``e``, ``e'``, ``U`` and the composite error (13 n), the solve S: ``14 n + 2 + S``.

Totals per robot-step:

- ``fast_math = true`` (default): **171 n + 263 flops, 3 sin_cos, 1 fmod** (N = 10: 1802);
- ``fast_math = false``: **147 n + 187 flops, n + 4 sin_cos, 1 fmod** (N = 10: 1510, 13).

(Until 2026-12-13 22:00 UTC the core recomputed the coefficients at every right-hand side:
``171 n + 300`` and ``147 n + 224``; the bench numbers measured before then used that count.)

Charged flop-equivalents: a ``sin_cos`` is two libm calls (Rust's ``f64::sin_cos`` is
``(sin, cos)``), each a range reduction plus a degree-~13 polynomial: 20 flops each, **40 per
sin_cos**; the fmod is charged 1. So ``flops_per_step`` = ``171 n + 384`` (fast; N = 10: 1923)
or ``187 n + 348`` (libm; N = 10: 2031) flop-equivalents.

Not counted (the core does it every step of this workload too, so the achieved rate is a lower
bound): the path projection and guidance update, the trigger's measurement error and threshold
(one ``exp``), the observer's copy of the true state, the divergence checks, the head angle
(another solve) and the metrics window.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "FLOPS_PER_FMOD",
    "FLOPS_PER_SIN_COS",
    "assumed_peak",
    "path_peak",
    "pd_flops_per_step",
]

FLOPS_PER_SIN_COS = 40
"""Flop-equivalents charged for one ``sin_cos`` (a libm ``sin`` and a ``cos``, 20 each)."""
FLOPS_PER_FMOD = 1
"""Flop-equivalents charged for the ``rem_euclid`` of the gait phase."""


def pd_flops_per_step(n_links: int, fast_math: bool = True) -> dict[str, Any]:
    """Counted operations per robot-step of the PD workload for ``n_links`` links and the
    core's ``fast_math`` setting.

    Returns the breakdown (arithmetic flops per part), the transcendental calls, and the totals
    ``arith`` (adds, muls, divs) and ``total`` (arith plus the charged flop-equivalents).
    """
    if n_links < 2:
        raise ValueError(f"n_links must be >= 2, got {n_links}")
    n = n_links - 1
    length = 2 * n + 6
    solve = 8 * n if fast_math else 4 * n - 2
    rhs = 18 * n + 25 + solve
    stage_heading = 3 * 22 if fast_math else 0
    parts = {
        "rk4_coefficients": 12,
        "rk4_ddt_u": 3 * n,
        "rk4_rhs_x4": 4 * rhs,
        "rk4_stages_and_update": 13 * length + 2,
        "rk4_stage_heading": stage_heading,
        "gait_reference": (16 if fast_math else 12) * n,
        "phase_and_time": 3,
        "pd_law_and_solve": 14 * n + 2 + solve,
    }
    arith = sum(parts.values())
    assert arith == (171 * n + 263 if fast_math else 147 * n + 187)
    sin_cos = 3 if fast_math else n + 4
    fmod = 1
    total = arith + FLOPS_PER_SIN_COS * sin_cos + FLOPS_PER_FMOD * fmod
    if fast_math:
        formulas = ("171 n + 263, 3 sin_cos, 1 fmod", "171 n + 384")
    else:
        formulas = ("147 n + 187, n + 4 sin_cos, 1 fmod", "187 n + 348")
    return {
        "n_links": n_links,
        "fast_math": fast_math,
        "parts": parts,
        "arith": arith,
        "sin_cos": sin_cos,
        "fmod": fmod,
        "flops_per_sin_cos": FLOPS_PER_SIN_COS,
        "flops_per_fmod": FLOPS_PER_FMOD,
        "total": total,
        "formula_arith": formulas[0] + " (n = N - 1)",
        "formula_total": formulas[1] + " flop-equivalents (40 per sin_cos, 1 per fmod)",
    }


def assumed_peak(cpu: dict[str, Any], cores: int) -> dict[str, Any]:
    """Assumed double-precision peak of ``cores`` cores of the CPU described by ``cpu`` (the
    ``cpu`` entry of :func:`usr_gym.bench.machine.machine_info`): flops per cycle per core from
    the micro-architecture, times the clock reported in ``/proc/cpuinfo``, times ``cores``."""
    vendor = cpu.get("vendor_id", "")
    family = cpu.get("cpu_family")
    model = cpu.get("model")
    flags = set(cpu.get("flags", []))
    if vendor == "AuthenticAMD" and family == 23 and model is not None and model < 0x30:
        per_cycle = 8
        why = (
            "AMD Zen/Zen+ (family 23, model < 0x30): 4 FP pipes of 128 bits, 2 of them FMA/MUL "
            "and 2 ADD; a 256-bit AVX2 op is split into two 128-bit halves. Peak = 2 FMA pipes x "
            "2 doubles x 2 flops = 8 DP flops/cycle (the same 8 is reachable without FMA: 2 MUL "
            "+ 2 ADD pipes x 2 doubles)"
        )
    elif vendor == "AuthenticAMD" and family in (23, 25):
        per_cycle = 16
        why = (
            "AMD Zen 2/3/4 (family 23 model >= 0x30, or 25): 2 FMA pipes of 256 bits = 2 x 4 "
            "doubles x 2 flops = 16 DP flops/cycle"
        )
    elif vendor == "AuthenticAMD" and family == 26 and "avx512f" in flags:
        per_cycle = 32
        why = "AMD Zen 5 (family 26): 2 FMA pipes of 512 bits = 32 DP flops/cycle"
    elif "avx512f" in flags:
        per_cycle = 32
        why = "AVX-512 with 2 FMA units: 2 x 8 doubles x 2 flops = 32 DP flops/cycle"
    elif "avx2" in flags and "fma" in flags:
        per_cycle = 16
        why = "AVX2 + FMA with 2 FMA units: 2 x 4 doubles x 2 flops = 16 DP flops/cycle"
    elif "avx" in flags:
        per_cycle = 8
        why = "AVX without FMA: one 256-bit add + one 256-bit mul per cycle = 8 DP flops/cycle"
    else:
        per_cycle = 4
        why = "SSE2: one 128-bit add + one 128-bit mul per cycle = 4 DP flops/cycle"
    mhz = float(cpu.get("mhz") or 0.0)
    ghz = mhz / 1000.0
    per_core = per_cycle * ghz
    return {
        "flops_per_cycle_per_core": per_cycle,
        "ghz": ghz,
        "per_core_gflops": per_core,
        "cores": cores,
        "gflops": per_core * cores,
        "why": why
        + f"; clock {ghz:.3f} GHz from /proc/cpuinfo 'cpu MHz' (under a hypervisor this is the "
        "host's nominal clock: a turbo clock above it would make the true peak higher and the "
        "reported fraction of peak an over-estimate)",
    }


def path_peak(cpu: dict[str, Any], cores: int, path: str) -> dict[str, Any]:
    """The peak the SIMD path ``path`` (``usr_gym.simd_info()["path"]``) can reach on ``cores``
    cores: the smaller of the CPU's peak (:func:`assumed_peak`) and what the path's instructions
    issue, 2 FP pipes x its register width in doubles x (2 with FMA, else 1) per cycle:
    ``portable`` 4-wide AVX2 (2-wide SSE2 without AVX2) without FMA: 8 (4); ``avx2`` and
    ``avx2x8`` 4-wide with FMA: 16; ``avx512`` 8-wide with FMA: 32."""
    hw = assumed_peak(cpu, cores)
    flags = set(cpu.get("flags", []))
    width, fma = {
        "portable": (4 if "avx2" in flags else 2, False),
        "avx2": (4, True),
        "avx2x8": (4, True),
        "avx512": (8, True),
    }.get(path, (2, False))
    isa = 2 * width * (2 if fma else 1)
    per_cycle = min(hw["flops_per_cycle_per_core"], isa)
    per_core = per_cycle * hw["ghz"]
    return {
        "path": path,
        "flops_per_cycle_per_core": per_cycle,
        "isa_flops_per_cycle": isa,
        "hw_flops_per_cycle": hw["flops_per_cycle_per_core"],
        "ghz": hw["ghz"],
        "cores": cores,
        "gflops": per_core * cores,
        "why": f"path {path}: 2 pipes x {width} doubles x {2 if fma else 1} flop"
        f"{'s (FMA)' if fma else ' (no FMA)'} = {isa} DP flops/cycle for its instructions; the "
        f"CPU issues {hw['flops_per_cycle_per_core']} ({hw['why']}); the smaller, {per_cycle}, "
        f"x {hw['ghz']:.3f} GHz x {cores} cores",
    }
