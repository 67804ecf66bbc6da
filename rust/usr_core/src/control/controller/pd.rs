//! The classic feedback-linearising PD joint law (Liljeback et al., Kelasidi et al.):
//! `U = m (phi_d'' + k_d (phi_d' - v_phi) + k_p (phi_d - phi)) + c_n v_phi - c_p v_t (A D^T) phi`.
//! No disturbance compensation (the literature's law): with the model (1) the closed loop is
//! `e'' + k_d e' + k_p e = d`, so a disturbance leaves a steady error of about `d / k_p`.
//! The reported "sliding variable" is `e' + (k_p/k_d) e` (rad/s), the PD's composite error.

use super::{ControlInput, JointModel};

/// The PD law (no dynamic state).
#[derive(Clone, Debug)]
pub(super) struct Pd {
    /// Proportional gain, 1/s^2.
    pub(super) kp: f64,
    /// Derivative gain, 1/s.
    pub(super) kd: f64,
}

impl Pd {
    /// Desired `U` per joint and the composite error `e' + (k_p/k_d) e`.
    pub(super) fn desired(
        &self,
        inp: &ControlInput,
        adt: &[f64],
        model: &JointModel,
        big_u: &mut [f64],
        s: &mut [f64],
    ) {
        let ratio = self.kp / self.kd;
        let n = big_u.len();
        // every slice cut to n, so the loop indexes without bounds checks
        let (phi, v_phi, adt, s) = (&inp.phi[..n], &inp.v_phi[..n], &adt[..n], &mut s[..n]);
        let (phi_d, phi_d_dot) = (&inp.phi_d[..n], &inp.phi_d_dot[..n]);
        let phi_d_ddot = &inp.phi_d_ddot[..n];
        let c_p_v_t = model.c_p * inp.v_t;
        for i in 0..n {
            let e = phi[i] - phi_d[i];
            let ed = v_phi[i] - phi_d_dot[i];
            // + cancel_terms (super): c_n v_phi - (c_p v_t) (A D^T phi), the same operations
            big_u[i] = model.m * (phi_d_ddot[i] - self.kd * ed - self.kp * e)
                + (model.c_n * v_phi[i] - c_p_v_t * adt[i]);
            s[i] = ed + ratio * e;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pd_law_terms() {
        let model = JointModel {
            m: 2.0,
            c_n: 3.0,
            c_p: 1.5,
        };
        let pd = Pd { kp: 20.0, kd: 5.0 };
        let (phi, v_phi, d_hat) = ([0.1], [0.3], [7.0]);
        let (phi_d, phi_d_dot, phi_d_ddot) = ([0.05], [0.2], [-0.4]);
        let inp = ControlInput {
            phi: &phi,
            v_phi: &v_phi,
            d_hat: &d_hat,
            phi_d: &phi_d,
            phi_d_dot: &phi_d_dot,
            phi_d_ddot: &phi_d_ddot,
            v_t: 0.2,
            dt_since_last: 0.001,
        };
        let adt = [0.25];
        let (mut u, mut s) = ([0.0], [0.0]);
        pd.desired(&inp, &adt, &model, &mut u, &mut s);
        // d_hat is ignored by the PD law
        let want =
            2.0 * (-0.4 + 5.0 * (0.2 - 0.3) + 20.0 * (0.05 - 0.1)) + 3.0 * 0.3 - 1.5 * 0.2 * 0.25;
        assert!((u[0] - want).abs() < 1e-14, "{} vs {want}", u[0]);
        assert!((s[0] - (0.1 + 4.0 * 0.05)).abs() < 1e-14);
    }
}
