//! The setup-time analysis of the FTESO (Appendix A.2, (A.7)-(A.18)): the matrices `H_1` (A.7)
//! and `H_2` (A.11), their Lyapunov solutions (A.8), (A.12) and the settling-time estimate (21)
//! (reconstruction, see [`analyse`]).

use super::ObserverParams;
use crate::error::{check_nonneg, check_positive, config_err, Result};
use nalgebra::{Matrix3, SMatrix, SVector};

/// Setup-time analysis of the FTESO (Appendix A.2, (A.7)-(A.18)).
#[derive(Clone, Debug, PartialEq)]
pub struct ObserverAnalysis {
    /// `H_1(xi)` (A.7) Hurwitz at both ends `xi = 1` and `xi = a_1`.
    pub hurwitz_1: bool,
    /// `H_2(xi)` (A.11) Hurwitz at both ends.
    pub hurwitz_2: bool,
    /// Largest real part of the eigenvalues of `H_1` over both ends (1/s).
    pub eig_h1_max_real: f64,
    /// Largest real part of the eigenvalues of `H_2` over both ends (1/s).
    pub eig_h2_max_real: f64,
    /// `(lambda_min, lambda_max)` of `M_1` solving `M_1 H_1 + H_1^T M_1 = -I` (A.9): the minimum
    /// over both ends of `xi` of `lambda_min` and the maximum of `lambda_max` (s).
    pub m1_eig: (f64, f64),
    /// Same for `M_2` (A.13).
    pub m2_eig: (f64, f64),
    /// The settling-time estimate (21) (s), reconstruction: see [`analyse`]. Infinite when a
    /// matrix is not Hurwitz or `eta <= l_bound`.
    pub t_bound_21: f64,
}

/// `H_j(xi)` of (A.7) / (A.11): first column `-xi g_i`, ones on the super-diagonal.
pub fn h_matrix(g: [f64; 3], xi: f64) -> Matrix3<f64> {
    Matrix3::new(
        -xi * g[0],
        1.0,
        0.0,
        -xi * g[1],
        0.0,
        1.0,
        -xi * g[2],
        0.0,
        0.0,
    )
}

/// Solve the Lyapunov equation `M H + H^T M = -Q` for symmetric `M` through the 9 x 9 Kronecker
/// system `(I (x) H^T + H^T (x) I) vec(M) = -vec(Q)` (column-major `vec`). `None` if singular.
pub fn lyapunov(h: &Matrix3<f64>, q: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let i3 = Matrix3::<f64>::identity();
    let ht = h.transpose();
    let a: SMatrix<f64, 9, 9> = i3.kronecker(&ht) + ht.kronecker(&i3);
    let b = SVector::<f64, 9>::from_iterator(q.iter().map(|v| -v));
    let v = a.lu().solve(&b)?;
    let m = Matrix3::from_iterator(v.iter().copied());
    Some(0.5 * (m + m.transpose()))
}

/// Largest real part of the eigenvalues of a 3 x 3 matrix.
pub(super) fn max_real_eig(h: &Matrix3<f64>) -> f64 {
    h.complex_eigenvalues()
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// `(lambda_min, lambda_max)` of a symmetric 3 x 3 matrix.
fn sym_eig_range(m: &Matrix3<f64>) -> (f64, f64) {
    let e = m.symmetric_eigenvalues();
    (e.min(), e.max())
}

/// Setup-time analysis (A.7)-(A.18) of the FTESO with `params`.
///
/// - `H_1(xi)`, `H_2(xi)` (A.7), (A.11) with gains `g_i = l_(1,i)^k_1`, resp. `l_(2,i)^k_1`
///   (the paper writes `xi l_(j,i)`, equal at the default `k_1 = 1`), at `xi = 1` and `xi = a_1`;
///   Hurwitz checked from the eigenvalues (for `xi` between the ends the Routh condition
///   `xi g_1 g_2 > g_3` is monotone in `xi`, so the ends suffice).
/// - `M_j` from `M_j H_j + H_j^T M_j = -Q_j` with `Q_j = I` ([`lyapunov`]).
/// - **Reconstruction of (21)** (the printed formula lost its fraction bars and exponents). With
///   `eps = max_i q_(1,i) k_1 < 1` (the inner degree closest to 1, the slowest) and
///   `lam = min_i p_(1,i) k_1 > 1`, and the fractional analogue of (A.10), (A.14):
///   `V_1' <= -lambda_min(Q_1) ||E||^(1+eps)` for `||E|| <= 1` and
///   `V_2' <= -Gamma ||E||^(1+lam)` for `||E|| >= 1` (`Gamma = gamma_factor lambda_min(Q_2)`,
///   the rate left after the `l(t)` term), the comparison lemma with
///   `lambda_min(M) ||E||^2 <= V <= lambda_max(M) ||E||^2` gives
///   phase 2 (from any `E` to `V_2 = lambda_min(M_2)`, hence `||E|| <= 1`):
///   `T_b = 2 lambda_max(M_2)^((1+lam)/2) / (Gamma (lam - 1) lambda_min(M_2)^((lam-1)/2))`;
///   phase 1 (from `V_1 <= lambda_max(M_1)` to 0): `T_a = 2 lambda_max(M_1) / (lambda_min(Q_1) (1 - eps))`;
///   phase 3 (A.17): `T_2 = chi / (eta - L)`.
///   `t_bound_21 = T_a + T_b + T_2` (worst `M` over both ends of `xi`). The premise treats the
///   nonlinear error system as the paper does (as if `H_j` were constant); it is an estimate, not
///   a proof — the measured settling of the simulated FTESO is reported in docs/model.md.
pub fn analyse(params: &ObserverParams) -> Result<ObserverAnalysis> {
    for i in 0..3 {
        params
            .channel(i)
            .validate(&format!("observer.channel_{}", i + 1))?;
    }
    check_nonneg("observer.eta", params.eta)?;
    check_positive("observer.chi", params.chi)?;
    check_nonneg("observer.l_bound", params.l_bound)?;
    if !(params.gamma_factor > 0.0 && params.gamma_factor < 1.0) {
        return Err(config_err(
            "observer.gamma_factor",
            format!("must be in (0, 1), got {}", params.gamma_factor),
        ));
    }
    let k = params.k_1;
    let g1 = params.l_1.map(|x| x.powf(k));
    let g2 = params.l_2.map(|x| x.powf(k));
    let q = Matrix3::<f64>::identity();
    let mut out = ObserverAnalysis {
        hurwitz_1: true,
        hurwitz_2: true,
        eig_h1_max_real: f64::NEG_INFINITY,
        eig_h2_max_real: f64::NEG_INFINITY,
        m1_eig: (f64::INFINITY, f64::NEG_INFINITY),
        m2_eig: (f64::INFINITY, f64::NEG_INFINITY),
        t_bound_21: f64::INFINITY,
    };
    for xi in [1.0, params.a_1] {
        for (g, hur, eig, m_eig) in [
            (
                g1,
                &mut out.hurwitz_1,
                &mut out.eig_h1_max_real,
                &mut out.m1_eig,
            ),
            (
                g2,
                &mut out.hurwitz_2,
                &mut out.eig_h2_max_real,
                &mut out.m2_eig,
            ),
        ] {
            let h = h_matrix(g, xi);
            let re = max_real_eig(&h);
            *eig = eig.max(re);
            *hur &= re < 0.0;
            match lyapunov(&h, &q) {
                Some(m) => {
                    let (lo, hi) = sym_eig_range(&m);
                    *m_eig = (m_eig.0.min(lo), m_eig.1.max(hi));
                }
                None => *m_eig = (f64::NAN, f64::NAN),
            }
        }
    }
    let eps = params.q.iter().fold(0.0f64, |a, &v| a.max(v * k));
    let lam = params.p.iter().fold(f64::INFINITY, |a, &v| a.min(v * k));
    let (m1_min, m1_max) = out.m1_eig;
    let (m2_min, m2_max) = out.m2_eig;
    if out.hurwitz_1 && out.hurwitz_2 && m1_min > 0.0 && m2_min > 0.0 && params.eta > params.l_bound
    {
        let q_min = 1.0; // lambda_min(Q_1) = lambda_min(Q_2) = 1
        let gamma = params.gamma_factor * q_min;
        let t_a = 2.0 * m1_max / (q_min * (1.0 - eps));
        let t_b = 2.0 * m2_max.powf(0.5 * (1.0 + lam))
            / (gamma * (lam - 1.0) * m2_min.powf(0.5 * (lam - 1.0)));
        let t_2 = params.chi / (params.eta - params.l_bound);
        out.t_bound_21 = t_a + t_b + t_2;
    }
    Ok(out)
}
