//! Time series of one robot: the data behind `usr_gym.simulate` and the paper's figures.

use crate::config::Config;
use crate::error::{check_range, Error, Result};
use crate::path::Path;
use crate::robot::Robot;
use std::sync::Arc;

/// One recorded channel: `width` values per sample, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    /// Channel name (see [`CHANNELS`]).
    pub name: &'static str,
    /// Values per sample (1 for scalars, `N - 1` for joint vectors, `N` for links).
    pub width: usize,
    /// `samples * width` values.
    pub data: Vec<f64>,
}

/// Names, widths ("1", "joints" or "links") and units of the recorded channels.
pub const CHANNELS: [(&str, &str, &str); 32] = [
    ("t", "1", "s"),
    ("px", "1", "m"),
    ("py", "1", "m"),
    ("theta", "1", "rad"),
    ("v_theta", "1", "rad/s"),
    ("v_t", "1", "m/s"),
    ("v_n", "1", "m/s"),
    ("e_s", "1", "m, cross-track error (22)"),
    ("e_theta", "1", "rad, heading error (23)"),
    ("theta_ref", "1", "rad, LOS heading reference"),
    ("delta", "1", "m, look-ahead distance (25)"),
    ("y_int", "1", "s, LOS integral state (24)"),
    ("phi_0", "1", "rad, joint offset of the heading law (26)"),
    ("s", "1", "m, arc length of the virtual particle"),
    ("gamma", "1", "rad, path tangent at the virtual particle"),
    ("path_x", "1", "m, virtual particle x"),
    ("path_y", "1", "m, virtual particle y"),
    ("head_rel", "1", "rad, head link angle minus path tangent"),
    ("event", "1", "1 when the step was an event, else 0"),
    ("events", "1", "cumulative events"),
    ("eta", "1", "rad^2, dynamic trigger variable (43)"),
    ("phi", "joints", "rad"),
    ("v_phi", "joints", "rad/s"),
    ("phi_d", "joints", "rad, joint reference (28)"),
    ("u", "joints", "N·m, held joint torque"),
    ("d", "joints", "rad/s^2, true lumped disturbance"),
    ("zhat_1", "joints", "rad, observer estimate of phi"),
    ("zhat_2", "joints", "rad/s, observer estimate of phi'"),
    ("zhat_3", "joints", "rad/s^2, observer estimate of d"),
    (
        "sliding",
        "joints",
        "sliding variable of the last control evaluation",
    ),
    ("link_x", "links", "m, link centre x"),
    ("link_y", "links", "m, link centre y"),
];

/// The result of [`simulate`].
#[derive(Clone, Debug)]
pub struct Trajectory {
    /// Recorded channels in the order of [`CHANNELS`].
    pub channels: Vec<Channel>,
    /// Number of samples.
    pub samples: usize,
    /// Metrics over the whole run `(name, value)`.
    pub metrics: Vec<(&'static str, f64)>,
    /// Divergence reason, if the robot diverged (recording stops there).
    pub diverged: Option<&'static str>,
    /// Events, control evaluations and steps of the run.
    pub events: u64,
    /// Control evaluations.
    pub evaluations: u64,
    /// Steps simulated.
    pub steps: u64,
    /// Minimum inter-event interval, steps.
    pub min_interval_steps: u64,
}

/// Simulate one robot of `cfg` for `duration` seconds, recording every `record_every` steps
/// (the initial state included). Noise stream `(seed, 0)`.
pub fn simulate(cfg: &Config, duration: f64, record_every: usize, seed: u64) -> Result<Trajectory> {
    cfg.validate()?;
    check_range("duration", duration, 0.0, 1e6)?;
    if record_every == 0 {
        return Err(Error::Invalid("record_every must be >= 1".into()));
    }
    let path = Arc::new(Path::new(&cfg.path)?);
    let mut r = Robot::new(Arc::new(cfg.clone()), path, seed, 0)?;
    let steps = (duration / cfg.dt).round() as usize;
    let n = r.n_joints();
    let links = n + 1;
    let cap = steps / record_every + 1;
    let mut channels: Vec<Channel> = CHANNELS
        .iter()
        .map(|(name, w, _)| {
            let width = match *w {
                "joints" => n,
                "links" => links,
                _ => 1,
            };
            Channel {
                name,
                width,
                data: Vec::with_capacity(cap * width),
            }
        })
        .collect();
    let mut lx = vec![0.0; links];
    let mut ly = vec![0.0; links];
    let mut events = 0u64;
    let mut samples = 0usize;
    let mut record = |r: &mut Robot, events: u64, channels: &mut Vec<Channel>| {
        let i = r.index();
        let x = r.state().to_vec();
        let g = *r.guidance_output();
        let head_rel = r.head_relative();
        r.link_positions(&mut lx, &mut ly);
        let scalars = [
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
            g.path_x,
            g.path_y,
            head_rel,
            if r.last_event() { 1.0 } else { 0.0 },
            events as f64,
            r.trigger.eta(),
        ];
        for (c, v) in channels.iter_mut().zip(scalars) {
            c.data.push(v);
        }
        let (z1, z2, z3) = r.estimates();
        let vecs: [&[f64]; 11] = [
            &x[i.phi()],
            &x[i.v_phi()],
            r.reference().0,
            r.torques(),
            r.disturbance(),
            z1,
            z2,
            z3,
            r.sliding(),
            &lx,
            &ly,
        ];
        for (c, v) in channels[scalars.len()..].iter_mut().zip(vecs) {
            c.data.extend_from_slice(v);
        }
    };
    record(&mut r, 0, &mut channels);
    samples += 1;
    for k in 1..=steps {
        r.step();
        if r.diverged().is_some() {
            break;
        }
        if r.last_event() {
            events += 1;
        }
        if k % record_every == 0 {
            record(&mut r, events, &mut channels);
            samples += 1;
        }
    }
    let st = r.trigger_stats();
    Ok(Trajectory {
        channels,
        samples,
        metrics: r.metrics().named(),
        diverged: r.diverged(),
        events: st.events,
        evaluations: r.evaluations(),
        steps: st.steps,
        min_interval_steps: st.min_interval_steps,
    })
}
