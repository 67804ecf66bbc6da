//! The SIMD dispatch paths: which pack width and arithmetic the plant's RK4 step and the
//! observer's `psi` (20) kernel run with.
//!
//! | path | pack type | lanes | FMA | instructions | runs on |
//! |---|---|---|---|---|---|
//! | `portable` | [`F64x4`] | 4 | no | AVX2 where the CPU has it, else the baseline (SSE2 on x86-64) | any CPU |
//! | `avx2` | [`F64x4Fma`] | 4 | yes | AVX2 + FMA | x86-64 with AVX2 and FMA |
//! | `avx2x8` | [`F64x8Fma`] | 8 | yes | AVX2 + FMA (two 256-bit halves) | x86-64 with AVX2 and FMA |
//! | `avx512` | [`F64x8Fma`] | 8 | yes | AVX-512F + FMA | x86-64 with AVX-512F |
//!
//! Every path is compiled on every x86-64 build (`#[target_feature]` instantiations of the one
//! generic sources in [`crate::plant::model`] and `control/observer`); [`SimdPath::runnable`]
//! says whether this CPU can run it. Other architectures, and x86-64 builds with
//! `USR_GYM_PORTABLE_BUILD` set, contain `portable` only ([`SimdPath::compiled`];
//! `cfg(x86_simd)`, set by `rust/usr_core/build.rs`). `portable` is the arithmetic of usr_core
//! 0.2.0 (no fused multiply-add), whatever the CPU: its bits are the same on every machine.
//! The three FMA paths perform the same IEEE operations lane for lane ([`crate::plant::simd`]),
//! so they give the same bits as each other on every machine too; between `portable` and an
//! FMA path the trajectories differ by rounding only (the tolerance is measured and tested in
//! [`crate::sim::lockstep`], stated in docs/model.md). Within one path the bits do not depend
//! on batch size or thread count.
//!
//! The active path is, in order: a thread's scoped override ([`with_path`], which the batch
//! installs in its worker threads), else the process-wide choice ([`set_path`], Python's
//! `usr_gym.set_simd_path`), else the environment variable `USR_GYM_SIMD` (read once:
//! `portable`, `avx2`, `avx2x8`, `avx512` or `auto`), else [`SimdPath::fastest`].
//!
//! [`F64x4`]: crate::plant::simd::F64x4
//! [`F64x4Fma`]: crate::plant::simd::F64x4Fma
//! [`F64x8Fma`]: crate::plant::simd::F64x8Fma

use crate::error::{Error, Result};
use std::cell::Cell;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::OnceLock;

/// One SIMD dispatch path (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SimdPath {
    /// 4 lanes, no FMA: the bits of usr_core 0.2.0 on every CPU.
    Portable,
    /// 4 lanes, FMA, AVX2 instructions.
    Avx2,
    /// 8 lanes, FMA, AVX2 instructions (two 256-bit registers per value).
    Avx2x8,
    /// 8 lanes, FMA, AVX-512F instructions.
    Avx512,
}

/// The environment variable that chooses the path at start-up.
pub const ENV_VAR: &str = "USR_GYM_SIMD";

impl SimdPath {
    /// Every path, in the order of [`SimdPath::name`]'s list.
    pub const ALL: [SimdPath; 4] = [
        SimdPath::Portable,
        SimdPath::Avx2,
        SimdPath::Avx2x8,
        SimdPath::Avx512,
    ];

    /// The path's name (`USR_GYM_SIMD`, `usr_gym.set_simd_path`).
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Portable => "portable",
            SimdPath::Avx2 => "avx2",
            SimdPath::Avx2x8 => "avx2x8",
            SimdPath::Avx512 => "avx512",
        }
    }

    /// The path called `name`, or an error naming the allowed values.
    pub fn parse(name: &str) -> Result<SimdPath> {
        SimdPath::ALL
            .into_iter()
            .find(|p| p.name() == name.trim().to_ascii_lowercase())
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "simd path must be one of {} (or \"auto\"), got {name:?}",
                    names()
                ))
            })
    }

    /// Robots per pack.
    pub fn lanes(self) -> usize {
        match self {
            SimdPath::Portable | SimdPath::Avx2 => 4,
            SimdPath::Avx2x8 | SimdPath::Avx512 => 8,
        }
    }

    /// Whether the path uses fused multiply-add.
    pub fn fma(self) -> bool {
        self != SimdPath::Portable
    }

    /// Whether this build contains the path: `portable` always, the others on x86-64 builds
    /// (`cfg(x86_simd)`, see `rust/usr_core/build.rs`).
    pub fn compiled(self) -> bool {
        cfg!(x86_simd) || self == SimdPath::Portable
    }

    /// Whether this CPU can run the path (false for a path this build lacks).
    pub fn runnable(self) -> bool {
        match self {
            SimdPath::Portable => true,
            SimdPath::Avx2 | SimdPath::Avx2x8 => has_avx2_fma(),
            SimdPath::Avx512 => has_avx512(),
        }
    }

    /// Why this process cannot run the path (`None`: it can), for error messages.
    fn unavailable(self) -> Option<String> {
        if !self.compiled() {
            Some("is not compiled into this build (x86-64 builds only)".into())
        } else if !self.runnable() {
            Some(format!(
                "needs the CPU features {}, which this CPU lacks",
                self.needs()
            ))
        } else {
            None
        }
    }

    /// The CPU features the path needs, as `/proc/cpuinfo` names them.
    pub fn needs(self) -> &'static str {
        match self {
            SimdPath::Portable => "",
            SimdPath::Avx2 | SimdPath::Avx2x8 => "avx2 fma",
            SimdPath::Avx512 => "avx512f fma",
        }
    }

    /// The default path of this CPU: `avx512` where AVX-512F exists, else `avx2x8` with AVX2
    /// and FMA (on AMD Zen 2 it runs the PD workload and the full stack in fewer instructions
    /// and less time than `avx2`: two 256-bit halves per value give two independent chains;
    /// docs/bench.md), else `portable`.
    pub fn fastest() -> SimdPath {
        if SimdPath::Avx512.runnable() {
            SimdPath::Avx512
        } else if SimdPath::Avx2x8.runnable() {
            SimdPath::Avx2x8
        } else {
            SimdPath::Portable
        }
    }
}

/// The allowed names, for error messages.
fn names() -> String {
    SimdPath::ALL.map(SimdPath::name).join(", ")
}

#[cfg(x86_simd)]
fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[cfg(not(x86_simd))]
fn has_avx2_fma() -> bool {
    false
}

#[cfg(x86_simd)]
fn has_avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f") && has_avx2_fma()
}

#[cfg(not(x86_simd))]
fn has_avx512() -> bool {
    false
}

/// The runnable paths' names, comma-separated.
fn runnable_names() -> String {
    runnable()
        .iter()
        .map(|p| p.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The paths this build contains, in [`SimdPath::ALL`] order.
pub fn compiled() -> Vec<SimdPath> {
    SimdPath::ALL.into_iter().filter(|p| p.compiled()).collect()
}

/// The paths this CPU runs, in [`SimdPath::ALL`] order.
pub fn runnable() -> Vec<SimdPath> {
    SimdPath::ALL.into_iter().filter(|p| p.runnable()).collect()
}

/// 0: not chosen by [`set_path`]; else `1 + index in SimdPath::ALL`.
static CHOSEN: AtomicU8 = AtomicU8::new(0);

thread_local! {
    static SCOPED: Cell<Option<SimdPath>> = const { Cell::new(None) };
}

/// What `USR_GYM_SIMD` asks for, read once: `Ok(None)` when unset, empty or `auto`.
pub fn env_request() -> &'static std::result::Result<Option<SimdPath>, String> {
    static ENV: OnceLock<std::result::Result<Option<SimdPath>, String>> = OnceLock::new();
    ENV.get_or_init(|| match std::env::var(ENV_VAR) {
        Err(_) => Ok(None),
        Ok(v) if v.trim().is_empty() || v.trim().eq_ignore_ascii_case("auto") => Ok(None),
        Ok(v) => match SimdPath::parse(&v) {
            Ok(p) => match p.unavailable() {
                None => Ok(Some(p)),
                Some(why) => Err(format!(
                    "{ENV_VAR}={v}: the {} path {why}; runnable: {}",
                    p.name(),
                    runnable_names()
                )),
            },
            Err(e) => Err(format!("{ENV_VAR}: {e}")),
        },
    })
}

/// The process-wide default: `USR_GYM_SIMD` if it names a runnable path, else the fastest
/// (an invalid value is reported once on stderr, and by `usr_gym.simd_info()["env_error"]`).
fn process_default() -> SimdPath {
    static DEFAULT: OnceLock<SimdPath> = OnceLock::new();
    *DEFAULT.get_or_init(|| match env_request() {
        Ok(Some(p)) => *p,
        Ok(None) => SimdPath::fastest(),
        Err(e) => {
            eprintln!(
                "usr_gym: {e}; using the {} path",
                SimdPath::fastest().name()
            );
            SimdPath::fastest()
        }
    })
}

/// The path the calling thread steps with now.
#[inline]
pub fn active() -> SimdPath {
    if let Some(p) = SCOPED.with(Cell::get) {
        return p;
    }
    match CHOSEN.load(Ordering::Relaxed) {
        0 => process_default(),
        i => SimdPath::ALL[usize::from(i) - 1],
    }
}

/// Choose the process-wide path (`None`: back to `USR_GYM_SIMD` or the fastest). An error if
/// this CPU cannot run it.
pub fn set_path(path: Option<SimdPath>) -> Result<()> {
    let code = match path {
        None => 0,
        Some(p) => {
            if let Some(why) = p.unavailable() {
                return Err(Error::Invalid(format!(
                    "simd path {:?} {why}; runnable: {}",
                    p.name(),
                    runnable_names()
                )));
            }
            SimdPath::ALL.iter().position(|&q| q == p).unwrap() as u8 + 1
        }
    };
    CHOSEN.store(code, Ordering::Relaxed);
    Ok(())
}

/// Run `f` with the calling thread's path set to `path` (restored afterwards, also on panic).
/// `path` must be runnable ([`SimdPath::runnable`]; checked).
pub fn with_path<R>(path: SimdPath, f: impl FnOnce() -> R) -> R {
    struct Restore(Option<SimdPath>);
    impl Drop for Restore {
        fn drop(&mut self) {
            SCOPED.with(|s| s.set(self.0));
        }
    }
    assert!(
        path.runnable(),
        "simd path {} is not runnable here",
        path.name()
    );
    let _restore = Restore(SCOPED.with(|s| s.replace(Some(path))));
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_names_list_the_allowed_values() {
        for p in SimdPath::ALL {
            assert_eq!(SimdPath::parse(p.name()).unwrap(), p);
        }
        assert_eq!(SimdPath::parse(" AVX2 ").unwrap(), SimdPath::Avx2);
        let e = SimdPath::parse("sse9").unwrap_err().to_string();
        assert!(e.contains("portable, avx2, avx2x8, avx512"), "{e}");
    }

    #[test]
    fn portable_always_runs_and_the_fastest_is_runnable() {
        assert!(SimdPath::Portable.runnable());
        assert!(SimdPath::fastest().runnable());
        assert!(runnable().contains(&SimdPath::Portable));
        for p in SimdPath::ALL {
            if !p.runnable() {
                eprintln!(
                    "skipped: this CPU cannot run the {} path (needs {})",
                    p.name(),
                    p.needs()
                );
                assert!(set_path(Some(p)).is_err());
            }
        }
    }

    #[test]
    fn a_build_contains_every_path_on_x86_64_and_portable_alone_elsewhere() {
        let want = if cfg!(x86_simd) {
            SimdPath::ALL.to_vec()
        } else {
            vec![SimdPath::Portable]
        };
        assert_eq!(compiled(), want);
        for p in SimdPath::ALL {
            // a runnable path is a compiled one
            assert!(!p.runnable() || p.compiled(), "{p:?}");
            if !p.compiled() {
                let e = set_path(Some(p)).unwrap_err().to_string();
                assert!(e.contains("not compiled into this build"), "{e}");
            }
        }
    }

    #[test]
    fn scoped_path_overrides_and_restores() {
        let before = active();
        with_path(SimdPath::Portable, || {
            assert_eq!(active(), SimdPath::Portable);
            if SimdPath::Avx2.runnable() {
                with_path(SimdPath::Avx2, || assert_eq!(active(), SimdPath::Avx2));
                assert_eq!(active(), SimdPath::Portable);
            }
        });
        assert_eq!(active(), before);
    }
}
