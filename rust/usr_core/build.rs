//! Sets `cfg(x86_simd)` where the x86-64 kernels (AVX2, FMA, AVX-512 builds and their run-time
//! dispatch) are compiled: on x86-64 targets, unless `USR_GYM_PORTABLE_BUILD` is set. Without
//! it only the `portable` path exists, as on every other architecture; the test suite builds
//! that configuration too (`scripts/run-tests.sh`), so the crate keeps compiling where there is no
//! x86-64.

fn main() {
    println!("cargo::rustc-check-cfg=cfg(x86_simd)");
    println!("cargo::rerun-if-env-changed=USR_GYM_PORTABLE_BUILD");
    let x86_64 = std::env::var("CARGO_CFG_TARGET_ARCH").is_ok_and(|a| a == "x86_64");
    if x86_64 && std::env::var_os("USR_GYM_PORTABLE_BUILD").is_none() {
        println!("cargo::rustc-cfg=x86_simd");
    }
}
