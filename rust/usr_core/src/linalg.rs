//! Tridiagonal structure of the model matrices of Eq. 1 (Liljeback et al. numbering).
//!
//! `A` and `D` are `(N-1) x N` with `A[i,i] = A[i,i+1] = 1`, `D[i,i] = 1`, `D[i,i+1] = -1`.
//! Then `A D^T` is tridiagonal with 0 on the diagonal, -1 below and +1 above it, and `D D^T` is
//! tridiagonal with 2 on the diagonal and -1 beside it. Nothing here forms a dense matrix: every
//! product is O(N) and the solve with `D D^T` is a Thomas sweep with precomputed coefficients.
//! Joint vectors have length `n = N - 1`, link vectors length `N`.

/// `out = (A D^T) x`, i.e. `out_i = x_(i+1) - x_(i-1)` (missing neighbours are zero).
#[inline]
pub fn adt_mul(x: &[f64], out: &mut [f64]) {
    let n = x.len();
    debug_assert_eq!(out.len(), n);
    for i in 0..n {
        let below = if i > 0 { x[i - 1] } else { 0.0 };
        let above = if i + 1 < n { x[i + 1] } else { 0.0 };
        out[i] = above - below;
    }
}

/// `x^T (A D^T) y` without forming the product vector.
#[inline]
pub fn adt_quad(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len();
    debug_assert_eq!(y.len(), n);
    let mut acc = 0.0;
    for i in 0..n {
        let below = if i > 0 { y[i - 1] } else { 0.0 };
        let above = if i + 1 < n { y[i + 1] } else { 0.0 };
        acc += x[i] * (above - below);
    }
    acc
}

/// `out = (D D^T) x`, i.e. `out_i = 2 x_i - x_(i-1) - x_(i+1)`.
#[inline]
pub fn ddt_mul(x: &[f64], out: &mut [f64]) {
    let n = x.len();
    debug_assert_eq!(out.len(), n);
    for i in 0..n {
        let below = if i > 0 { x[i - 1] } else { 0.0 };
        let above = if i + 1 < n { x[i + 1] } else { 0.0 };
        out[i] = 2.0 * x[i] - below - above;
    }
}

/// Precomputed Thomas-algorithm coefficients for solving `(D D^T) w = r` of size `n = N - 1`.
#[derive(Clone, Debug)]
pub struct DdtSolver {
    /// Modified super-diagonal `c'_i`.
    cprime: Vec<f64>,
    /// Reciprocal of the modified diagonal `1 / (2 + c'_(i-1))`.
    inv_diag: Vec<f64>,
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
        Self { cprime, inv_diag }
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
    #[inline]
    pub fn solve(&self, rhs: &[f64], out: &mut [f64]) {
        let n = self.cprime.len();
        debug_assert_eq!(rhs.len(), n);
        debug_assert_eq!(out.len(), n);
        // forward sweep: d'_i = (r_i - a_i d'_(i-1)) / diag_i with a_i = -1
        let mut prev = 0.0;
        for i in 0..n {
            let d = (rhs[i] + if i > 0 { prev } else { 0.0 }) * self.inv_diag[i];
            out[i] = d;
            prev = d;
        }
        // back substitution: w_i = d'_i - c'_i w_(i+1)
        for i in (0..n.saturating_sub(1)).rev() {
            out[i] -= self.cprime[i] * out[i + 1];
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
            let dbar = d.transpose() * ddt.try_inverse().unwrap();
            let want = &dbar * &xv;
            let mut scratch = vec![0.0; n];
            let mut outn = vec![0.0; n_links];
            solver.dbar_mul(&x, &mut scratch, &mut outn);
            for j in 0..n_links { prop_assert!((outn[j] - want[j]).abs() < 1e-10); }
        }
    }
}
