//! The named per-robot quantities that leave the core: one list, used by the time series of
//! [`crate::sim::record`] and by the batch state the binding exports, so the two never drift apart.

use crate::sim::robot::Robot;

/// Scalar observables: `(name, unit and meaning)`, in the order of [`scalars`].
pub const SCALARS: [(&str, &str); 24] = [
    ("t", "s, time since the reset"),
    ("px", "m, centre of mass x"),
    ("py", "m, centre of mass y"),
    ("theta", "rad, mean heading"),
    ("v_theta", "rad/s, heading rate"),
    ("v_t", "m/s, tangential velocity (relative to the water)"),
    ("v_n", "m/s, normal velocity (relative to the water)"),
    ("e_s", "m, cross-track error (22)"),
    ("e_theta", "rad, heading error (23)"),
    ("theta_ref", "rad, LOS heading reference"),
    ("delta", "m, look-ahead distance (25)"),
    ("y_int", "s, LOS integral state (24)"),
    ("phi_0", "rad, joint offset of the heading law (26)"),
    ("s", "m, arc length of the virtual particle"),
    ("gamma", "rad, path tangent at the virtual particle"),
    ("kappa", "1/m, path curvature at the virtual particle"),
    ("path_x", "m, virtual particle x"),
    ("path_y", "m, virtual particle y"),
    ("head_rel", "rad, head link angle minus path tangent"),
    ("psi", "rad, gait phase in [0, 2 pi)"),
    ("progress", "m, path progress since the reset"),
    ("path_length", "m, length of the robot's path"),
    ("event", "1 when the last step was an event, else 0"),
    ("eta", "rad^2, dynamic trigger variable (43)"),
];

/// Joint-vector observables (length `N - 1` each), in the order of [`joints`].
pub const JOINTS: [(&str, &str); 9] = [
    ("phi", "rad, joint angles"),
    ("v_phi", "rad/s, joint rates"),
    ("phi_d", "rad, joint reference (28)"),
    ("u", "N·m, held joint torque"),
    ("d", "rad/s^2, true lumped disturbance"),
    ("zhat_1", "rad, observer estimate of phi"),
    ("zhat_2", "rad/s, observer estimate of phi'"),
    ("zhat_3", "rad/s^2, observer estimate of d"),
    ("sliding", "sliding variable of the last control evaluation"),
];

/// The values of [`SCALARS`] for robot `r` now (`&mut` only for the link-angle scratch space).
pub fn scalars(r: &mut Robot) -> [f64; 24] {
    let head_rel = r.head_relative();
    let i = r.index();
    let x = r.state();
    let g = r.guidance_output();
    [
        r.time(),
        x[i.px()],
        x[i.py()],
        x[i.theta()],
        x[i.v_theta()],
        x[i.v_t()],
        x[i.v_n()],
        g.e_s,
        g.e_theta,
        g.theta_ref,
        g.delta,
        g.y_int,
        g.phi_0,
        g.s,
        g.gamma,
        g.kappa,
        g.path_x,
        g.path_y,
        head_rel,
        r.gait_phase(),
        r.progress(),
        r.path().length(),
        if r.last_event() { 1.0 } else { 0.0 },
        r.trigger_eta(),
    ]
}

/// The vectors of [`JOINTS`] for robot `r` now.
pub fn joints(r: &Robot) -> [&[f64]; 9] {
    let i = r.index();
    let x = r.state();
    let z = r.estimates();
    [
        &x[i.phi()],
        &x[i.v_phi()],
        r.reference().phi_d,
        r.torques(),
        r.disturbance(),
        z.zhat_1,
        z.zhat_2,
        z.zhat_3,
        r.sliding(),
    ]
}
