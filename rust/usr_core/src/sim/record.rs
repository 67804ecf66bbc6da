//! Time series of one robot: the data behind `usr_gym.simulate` and the paper's figures.

use crate::error::{check_range, Error, Result};
use crate::guidance::path::Path;
use crate::sim::config::Config;
use crate::sim::observables;
use crate::sim::robot::Robot;
use std::sync::Arc;

/// One recorded channel: `width` values per sample, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    /// Channel name (see [`channels`]).
    pub name: &'static str,
    /// Values per sample (1 for scalars, `N - 1` for joint vectors, `N` for links).
    pub width: usize,
    /// `samples * width` values.
    pub data: Vec<f64>,
}

/// Names, widths ("1", "joints" or "links") and units of the recorded channels: the scalar
/// observables, the cumulative event count, the joint observables and the link centres.
pub fn channels() -> Vec<(&'static str, &'static str, &'static str)> {
    let mut c: Vec<_> = observables::SCALARS
        .iter()
        .map(|&(n, u)| (n, "1", u))
        .collect();
    c.push(("events", "1", "cumulative events"));
    c.extend(observables::JOINTS.iter().map(|&(n, u)| (n, "joints", u)));
    c.push(("link_x", "links", "m, link centre x"));
    c.push(("link_y", "links", "m, link centre y"));
    c
}

/// The result of [`simulate`].
#[derive(Clone, Debug)]
pub struct Trajectory {
    /// Recorded channels in the order of [`channels`].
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
    let mut channels: Vec<Channel> = channels()
        .into_iter()
        .map(|(name, w, _)| {
            let width = match w {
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
        let scalars = observables::scalars(r);
        let ns = scalars.len();
        for (c, v) in channels.iter_mut().zip(scalars) {
            c.data.push(v);
        }
        channels[ns].data.push(events as f64);
        for (c, v) in channels[ns + 1..].iter_mut().zip(observables::joints(r)) {
            c.data.extend_from_slice(v);
        }
        r.link_positions(&mut lx, &mut ly);
        let nc = channels.len();
        channels[nc - 2].data.extend_from_slice(&lx);
        channels[nc - 1].data.extend_from_slice(&ly);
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
