"""Smoke test of an installed usr_gym wheel (run by scripts/test-wheel.sh in a fresh venv).

``--stage base``: the base install (numpy, threadpoolctl): the package imports from the venv,
its three version numbers agree, nothing needing gymnasium is imported or registered, a TOML
scenario loads (tomli on Python 3.10), ``simulate`` and ``BatchSimulator`` run and pickle.

``--stage env``: after installing the ``env`` extra: a ``gym.make`` episode to its end, an env
pickled mid-episode continues bit-identically, the native vector env, the run-time SIMD dispatch
(the AVX2 and the portable path give the same bits from the wheel's extension), and the
``usr-gym`` console script (every subcommand's ``--help``, a short ``simulate``; ``train``
without a checkout) and the ``python -m`` forms.

Both stages check that no Rust toolchain is on ``PATH``. Run from outside the source checkout
(the checkout's ``usr_gym/`` must not shadow the installed package).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import importlib.util
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def check(cond: object, what: str) -> None:
    if not cond:
        raise SystemExit(f"smoke test FAILED: {what}")
    print(f"  ok  {what}")


def run(cmd: list[str], **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, check=False, **kw)  # type: ignore[call-overload]


def stage_common() -> None:
    import usr_gym

    print(f"Python {sys.version.split()[0]}, usr_gym {usr_gym.__version__} from {usr_gym.__file__}")
    check(
        shutil.which("cargo") is None and shutil.which("rustc") is None, "no Rust toolchain on PATH"
    )
    check(
        Path(usr_gym.__file__).resolve().is_relative_to(Path(sys.prefix).resolve()),
        "usr_gym is imported from the venv, not from a checkout",
    )
    check(
        importlib.metadata.version("usr-gym") == usr_gym.__version__ == usr_gym._core.__version__,
        f"versions agree (metadata, __version__, _core: {usr_gym._core.__version__})",
    )
    check(Path(usr_gym._core.__file__).name.endswith(".abi3.so"), "the extension is abi3")


def stage_base() -> None:
    stage_common()
    import usr_gym

    check(importlib.util.find_spec("gymnasium") is None, "gymnasium is not installed")
    check(
        not any(
            m == "gymnasium" or m.startswith(("gymnasium.", "usr_gym.envs")) for m in sys.modules
        ),
        "import usr_gym imported nothing that needs gymnasium",
    )
    with tempfile.TemporaryDirectory() as tmp:
        toml = Path(tmp) / "s.toml"
        toml.write_text('[controller]\nkind = "ref1"\n\n[gait]\nalpha = 0.05\n')
        cfg = usr_gym.load_config(toml)
    check(cfg["controller"]["kind"] == "ref1" and cfg["gait"]["alpha"] == 0.05, "a TOML file loads")
    out = usr_gym.simulate(cfg, duration=2.0, record_every=10)
    check(
        out["e_s"].shape == (201,) and np.isfinite(out["info"]["metrics"]["rmse_e_s"]),
        "simulate: 2 s, 201 samples, finite metrics",
    )
    sim = usr_gym.BatchSimulator(None, num_envs=8, seed=0)
    sim.step(100)
    clone = pickle.loads(pickle.dumps(sim))
    sim.step(100)
    clone.step(100)
    check(
        sim.get_state() == clone.get_state(),
        "BatchSimulator: pickled copy continues bit-identically",
    )
    check(np.all(np.isfinite(sim.state()["phi"])), "BatchSimulator: 8 robots, finite state")


def full_stack_hash(no_avx2: bool) -> tuple[str, float]:
    """Hash of a full-stack batch (FTESO, NTSM, dynamic trigger, composite disturbance) stepped
    in a fresh process, with or without ``USR_GYM_NO_AVX2`` (read once, at the first use)."""
    code = (
        "import hashlib, time, usr_gym\n"
        "sim = usr_gym.BatchSimulator(None, num_envs=8, seed=3)\n"
        "t = time.perf_counter(); sim.step(2000); t = time.perf_counter() - t\n"
        "print(hashlib.sha256(sim.get_state()).hexdigest(), t)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "USR_GYM_NO_AVX2"}
    if no_avx2:
        env["USR_GYM_NO_AVX2"] = "1"
    p = run([sys.executable, "-c", code], env=env)
    if p.returncode != 0:
        raise SystemExit(f"smoke test FAILED: full-stack run\n{p.stderr}")
    digest, seconds = p.stdout.split()
    return digest, float(seconds)


def simd_dispatch() -> None:
    import usr_gym

    flags = ""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        flags = next((ln for ln in cpuinfo.read_text().splitlines() if ln.startswith("flags")), "")
    has_avx2 = " avx2" in flags
    so = usr_gym._core.__file__
    if shutil.which("objdump"):
        dis = run(["objdump", "-d", "--no-show-raw-insn", so]).stdout
        check("%ymm" in dis, "the wheel's extension contains the AVX2 (256-bit) kernels")
    avx, t_avx = full_stack_hash(no_avx2=False)
    portable, t_portable = full_stack_hash(no_avx2=True)
    check(avx == portable, "run-time dispatch: default and USR_GYM_NO_AVX2=1 give the same bits")
    print(
        f"      CPU has AVX2: {has_avx2}; full stack, 8 robots x 2000 steps: "
        f"{t_avx:.3f} s dispatched, {t_portable:.3f} s portable (informational)"
    )


def gym_episode() -> None:
    import gymnasium as gym

    import usr_gym  # noqa: F401  (registers the environments)

    check("usr_gym/PathFollowing-v0" in gym.registry, "usr_gym/PathFollowing-v0 is registered")
    env = gym.make("usr_gym/PathFollowing-v0", max_episode_time=10.0)
    obs, _ = env.reset(seed=5)
    env.action_space.seed(5)
    steps, done, copy = 0, False, None
    while not done:
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        steps += 1
        done = terminated or truncated
        if steps == 5:
            copy = pickle.loads(pickle.dumps(env))
            rng_state = env.action_space.np_random.bit_generator.state
    check(
        done and steps <= 20 and np.all(np.isfinite(obs)),
        f"gym.make episode: {steps} steps to its end",
    )
    # the pickled copy (taken after step 5) replays steps 6.. with the same actions
    assert copy is not None
    copy.action_space.np_random.bit_generator.state = rng_state
    for _ in range(steps - 5):
        obs2, *_ = copy.step(copy.action_space.sample())
    check(np.array_equal(obs, obs2), "an env pickled mid-episode continues bit-identically")
    env.close()
    copy.close()
    vec = gym.make_vec(
        "usr_gym/PathFollowing-v0", num_envs=4, vectorization_mode="vector_entry_point"
    )
    vobs, _ = vec.reset(seed=0)
    vobs, r, *_ = vec.step(vec.action_space.sample())
    check(vobs.shape[0] == 4 and np.all(np.isfinite(r)), "make_vec vector_entry_point: 4 envs step")
    vec.close()


def console_scripts() -> None:
    import usr_gym

    exe = str(Path(sys.executable).parent / "usr-gym")  # the venv's, PATH aside
    check(Path(exe).is_file(), "usr-gym is installed in the venv's bin/")
    p = run([exe, "--version"])
    check(p.returncode == 0 and usr_gym.__version__ in p.stdout, "usr-gym --version")
    p = run([exe, "--help"])
    check(p.returncode == 0 and all(c in p.stdout for c in ("simulate", "train")), "usr-gym --help")
    has_plot = importlib.util.find_spec("matplotlib") is not None
    for sub in ("simulate", "evaluate", "reproduce", "bench"):
        p = run([exe, sub, "--help"])
        if sub == "reproduce" and not has_plot:  # its figures need the plot extra
            check(
                p.returncode == 2 and 'pip install "usr-gym[plot]"' in p.stderr,
                "usr-gym reproduce --help without matplotlib names the plot extra",
            )
            continue
        check(p.returncode == 0 and "usage:" in p.stdout, f"usr-gym {sub} --help")
        p = run([sys.executable, "-m", f"usr_gym.{sub}", "--help"])
        check(p.returncode == 0 and "usage:" in p.stdout, f"python -m usr_gym.{sub} --help")
    with tempfile.TemporaryDirectory() as tmp:
        p = run([exe, "train", "--help"], cwd=tmp)
        check(
            p.returncode == 0 and "source checkout" in p.stdout,
            "usr-gym train --help (no checkout)",
        )
        p = run([exe, "train"], cwd=tmp)
        check(
            p.returncode == 2 and "source checkout" in p.stderr,
            "usr-gym train: exit 2 without a checkout",
        )
        out = Path(tmp) / "run.npz"
        p = run([exe, "simulate", "--duration", "2", "--out", str(out)], cwd=tmp)
        check(
            p.returncode == 0 and out.is_file() and "rmse" in p.stdout,
            "usr-gym simulate --duration 2",
        )


def stage_env() -> None:
    stage_common()
    simd_dispatch()
    gym_episode()
    console_scripts()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stage", choices=["base", "env"], required=True)
    stage = ap.parse_args().stage
    t = time.perf_counter()
    print(f"== smoke test, stage {stage}")
    stage_base() if stage == "base" else stage_env()
    print(f"== smoke test, stage {stage}: passed in {time.perf_counter() - t:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
