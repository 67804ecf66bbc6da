//! Tridiagonal structure of the model matrices of Eq. 1 (Liljeback et al. numbering).
//!
//! `A` and `D` are `(N-1) x N` with `A[i,i] = A[i,i+1] = 1`, `D[i,i] = 1`, `D[i,i+1] = -1`.
//! Then `A D^T` is tridiagonal with 0 on the diagonal, -1 below and +1 above it, and `D D^T` is
//! tridiagonal with 2 on the diagonal and -1 beside it. Nothing here forms a dense matrix: every
//! product is O(N) and the solve with `D D^T` is a Thomas sweep with precomputed coefficients.
//! Joint vectors have length `n = N - 1`, link vectors length `N`. The kernels are generic over
//! [`Real`]: one robot or a pack ([`crate::plant::simd`]), same bits per lane. Products are
//! accumulated with [`Real::mul_add`]: one rounding on the FMA paths, the plain `acc + a * b` (the
//! same bits as before it existed) otherwise.

use crate::plant::simd::Real;

/// `out = (A D^T) x`, i.e. `out_i = x_(i+1) - x_(i-1)` (missing neighbours are zero).
#[inline(always)]
pub fn adt_mul<V: Real>(x: &[V], out: &mut [V]) {
    let n = x.len();
    let out = &mut out[..n];
    let zero = V::splat(0.0);
    match n {
        0 => {}
        1 => out[0] = zero, // 0 - 0
        _ => {
            // the ends (missing neighbours are 0), then the interior without bounds checks
            out[0] = x[1] - zero;
            out[n - 1] = zero - x[n - 2];
            for (o, w) in out[1..n - 1].iter_mut().zip(x.windows(3)) {
                *o = w[2] - w[0];
            }
        }
    }
}

/// `x^T (A D^T) y` without forming the product vector.
#[inline(always)]
pub fn adt_quad<V: Real>(x: &[V], y: &[V]) -> V {
    let n = x.len();
    let y = &y[..n];
    let zero = V::splat(0.0);
    let mut acc = zero;
    match n {
        0 => {}
        1 => acc = acc + x[0] * zero, // x_0 (0 - 0)
        _ => {
            // summed in index order, as the plain loop over i with 0 for missing neighbours
            acc = x[0].mul_add(y[1] - zero, acc);
            for (xi, w) in x[1..n - 1].iter().zip(y.windows(3)) {
                acc = xi.mul_add(w[2] - w[0], acc);
            }
            acc = x[n - 1].mul_add(zero - y[n - 2], acc);
        }
    }
    acc
}

/// `out = (D D^T) x`, i.e. `out_i = 2 x_i - x_(i-1) - x_(i+1)`.
#[inline(always)]
pub fn ddt_mul<V: Real>(x: &[V], out: &mut [V]) {
    let n = x.len();
    let out = &mut out[..n];
    let zero = V::splat(0.0);
    let two = V::splat(2.0);
    match n {
        0 => {}
        1 => out[0] = two * x[0] - zero - zero,
        _ => {
            out[0] = two * x[0] - zero - x[1];
            out[n - 1] = two * x[n - 1] - x[n - 2] - zero;
            for (o, w) in out[1..n - 1].iter_mut().zip(x.windows(3)) {
                *o = two * w[1] - w[0] - w[2];
            }
        }
    }
}

/// Precomputed Thomas-algorithm coefficients for solving `(D D^T) w = r` of size `n = N - 1`.
#[derive(Clone, Debug)]
pub struct DdtSolver {
    /// Modified super-diagonal `c'_i`.
    cprime: Vec<f64>,
    /// Reciprocal of the modified diagonal `1 / (2 + c'_(i-1))`.
    inv_diag: Vec<f64>,
    /// Use the closed-form inverse ([`DdtSolver::solve`]) instead of the Thomas sweep.
    closed_form: bool,
    /// `i + 1` and `n - i` (0-based `i`): the weights of the closed form's prefix sums.
    w_fwd: Vec<f64>,
    w_bwd: Vec<f64>,
    /// `1 / (n + 1)`.
    inv_np1: f64,
}

impl DdtSolver {
    /// Coefficients for joint vectors of length `n` (`n >= 1`).
    pub fn new(n: usize) -> Self {
        let mut cprime = vec![0.0; n];
        let mut inv_diag = vec![0.0; n];
        let mut prev = 0.0;
        for i in 0..n {
            // Row i: -1 * w_(i-1) + 2 * w_i - 1 * w_(i+1); after elimination the diagonal is
            // 2 - (-1) * c'_(i-1) = 2 + c'_(i-1).
            let diag = if i == 0 { 2.0 } else { 2.0 + prev };
            inv_diag[i] = 1.0 / diag;
            cprime[i] = -inv_diag[i];
            prev = cprime[i];
        }
        Self {
            cprime,
            inv_diag,
            closed_form: false,
            w_fwd: (0..n).map(|i| (i + 1) as f64).collect(),
            w_bwd: (0..n).map(|i| (n - i) as f64).collect(),
            inv_np1: 1.0 / (n + 1) as f64,
        }
    }

    /// Choose the closed-form inverse (true) or the Thomas sweep (false, the default and the
    /// straightforward path) for [`DdtSolver::solve`]. The two agree to rounding (a few
    /// `n eps |x|`; tested against a dense LU solve).
    #[must_use]
    pub fn with_closed_form(mut self, on: bool) -> Self {
        self.closed_form = on;
        self
    }

    /// Whether [`DdtSolver::solve`] uses the closed form.
    pub fn is_closed_form(&self) -> bool {
        self.closed_form
    }

    /// Length of the vectors this solver handles.
    pub fn len(&self) -> usize {
        self.cprime.len()
    }

    /// Whether the solver is for empty vectors.
    pub fn is_empty(&self) -> bool {
        self.cprime.is_empty()
    }

    /// Solve `(D D^T) out = rhs`. `out` may not alias `rhs`.
    ///
    /// Thomas sweep, or (with [`DdtSolver::with_closed_form`]) the closed-form inverse of the
    /// discrete Laplacian, `((D D^T)^-1)_(ij) = min(i,j) (n+1-max(i,j)) / (n+1)` (1-based):
    /// `w_i = ((n+1-i) P_i + i S_i) / (n+1)` with the prefix sum `P_i = sum_(j<=i) j x_j` and
    /// the suffix sum `S_i = sum_(j>i) (n+1-j) x_j`. Both are O(n), but the Thomas sweep is two
    /// chains of dependent multiply-adds (latency-bound: a quarter of the PD workload's time,
    /// perf), the closed form two independent chains of additions.
    #[inline(always)]
    pub fn solve<V: Real>(&self, rhs: &[V], out: &mut [V]) {
        if self.closed_form {
            self.solve_closed_form(rhs, out);
        } else {
            self.solve_thomas(rhs, out);
        }
    }

    /// The last component of [`DdtSolver::solve`] alone, in O(n) and with the same bits, when the
    /// closed form is on (`None` otherwise). With the closed form it is `P_n / (n + 1)`.
    #[inline]
    pub fn closed_form_last(&self, rhs: &[f64]) -> Option<f64> {
        if !self.closed_form {
            return None;
        }
        let n = self.w_fwd.len();
        let (rhs, wf) = (&rhs[..n], &self.w_fwd[..n]);
        let mut p = 0.0;
        for i in 0..n {
            p += wf[i] * rhs[i];
        }
        // the first step of the backward pass of `solve_closed_form` (suffix sum 0)
        Some((self.w_bwd[n - 1] * p + wf[n - 1] * 0.0) * self.inv_np1)
    }

    #[inline(always)]
    fn solve_closed_form<V: Real>(&self, rhs: &[V], out: &mut [V]) {
        let n = self.w_fwd.len();
        debug_assert_eq!(rhs.len(), n);
        debug_assert_eq!(out.len(), n);
        let (rhs, out) = (&rhs[..n], &mut out[..n]);
        let (wf, wb) = (&self.w_fwd[..n], &self.w_bwd[..n]);
        let mut p = V::splat(0.0);
        for i in 0..n {
            p = V::splat(wf[i]).mul_add(rhs[i], p);
            out[i] = p;
        }
        let mut sfx = V::splat(0.0);
        let inv_np1 = V::splat(self.inv_np1);
        for i in (0..n).rev() {
            // (wb out + wf sfx) / (n + 1), the first product rounded on its own
            out[i] = V::splat(wf[i]).mul_add(sfx, V::splat(wb[i]) * out[i]) * inv_np1;
            sfx = V::splat(wb[i]).mul_add(rhs[i], sfx);
        }
    }

    #[inline(always)]
    fn solve_thomas<V: Real>(&self, rhs: &[V], out: &mut [V]) {
        let n = self.cprime.len();
        debug_assert_eq!(rhs.len(), n);
        debug_assert_eq!(out.len(), n);
        let zero = V::splat(0.0);
        // forward sweep: d'_i = (r_i - a_i d'_(i-1)) / diag_i with a_i = -1
        let mut prev = zero;
        for i in 0..n {
            let d = (rhs[i] + if i > 0 { prev } else { zero }) * V::splat(self.inv_diag[i]);
            out[i] = d;
            prev = d;
        }
        // back substitution: w_i = d'_i - c'_i w_(i+1)
        for i in (0..n.saturating_sub(1)).rev() {
            // out_i - c'_i out_(i+1) as (-c'_i) out_(i+1) + out_i (the same bits unfused)
            out[i] = (-V::splat(self.cprime[i])).mul_add(out[i + 1], out[i]);
        }
    }

    /// `out = Dbar x = D^T (D D^T)^-1 x` (length `N = n + 1`); `scratch` has length `n`.
    /// Used for the link angles `theta_links = theta + Dbar phi` and the `A Dbar` term of Eq. 1.
    #[inline]
    pub fn dbar_mul(&self, x: &[f64], scratch: &mut [f64], out: &mut [f64]) {
        let n = self.cprime.len();
        debug_assert_eq!(out.len(), n + 1);
        self.solve(x, scratch);
        // (D^T w)_j = w_j - w_(j-1)
        for j in 0..=n {
            let wj = if j < n { scratch[j] } else { 0.0 };
            let wjm = if j > 0 { scratch[j - 1] } else { 0.0 };
            out[j] = wj - wjm;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;
    use proptest::prelude::*;

    fn dense_a_d(n_links: usize) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = n_links - 1;
        let mut a = DMatrix::zeros(n, n_links);
        let mut d = DMatrix::zeros(n, n_links);
        for i in 0..n {
            a[(i, i)] = 1.0;
            a[(i, i + 1)] = 1.0;
            d[(i, i)] = 1.0;
            d[(i, i + 1)] = -1.0;
        }
        (a, d)
    }

    proptest! {
        #[test]
        fn tridiagonal_ops_match_dense(n_links in 2usize..25, seed in 0u64..1000) {
            let n = n_links - 1;
            let x: Vec<f64> = (0..n).map(|i| ((i as f64 + 1.0) * (seed as f64 + 0.37)).sin()).collect();
            let (a, d) = dense_a_d(n_links);
            let xv = nalgebra::DVector::from_vec(x.clone());
            let adt = &a * d.transpose();
            let ddt = &d * d.transpose();
            let mut out = vec![0.0; n];
            adt_mul(&x, &mut out);
            let want = &adt * &xv;
            for i in 0..n { prop_assert!((out[i] - want[i]).abs() < 1e-12); }
            prop_assert!((adt_quad(&x, &x) - xv.dot(&want)).abs() < 1e-12);
            ddt_mul(&x, &mut out);
            let want = &ddt * &xv;
            for i in 0..n { prop_assert!((out[i] - want[i]).abs() < 1e-12); }
            let solver = DdtSolver::new(n);
            solver.solve(&x, &mut out);
            let want = ddt.clone().lu().solve(&xv).unwrap();
            for i in 0..n { prop_assert!((out[i] - want[i]).abs() < 1e-10); }
            let closed = DdtSolver::new(n).with_closed_form(true);
            let mut out2 = vec![0.0; n];
            closed.solve(&x, &mut out2);
            for i in 0..n { prop_assert!((out2[i] - want[i]).abs() < 1e-10 * (1.0 + want[i].abs())); }
            let dbar = d.transpose() * ddt.try_inverse().unwrap();
            let want = &dbar * &xv;
            let mut scratch = vec![0.0; n];
            let mut outn = vec![0.0; n_links];
            solver.dbar_mul(&x, &mut scratch, &mut outn);
            for j in 0..n_links { prop_assert!((outn[j] - want[j]).abs() < 1e-10); }
        }
    }
}
