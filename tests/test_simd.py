"""The SIMD dispatch paths through the built module: info, pinning, determinism per path and
the tolerance between paths."""

import os
import platform
import subprocess
import sys

import numpy as np
import pytest

import usr_gym

CROSS_PATH_TOL = 1e-8  # as rust/usr_core/tests/simd_paths.rs


@pytest.fixture
def restore_path():
    yield
    usr_gym.set_simd_path(None)


def _state(k: int = 11, steps: int = 2000, threads: int = 2) -> np.ndarray:
    b = usr_gym.BatchSimulator(None, num_envs=k, seed=4, num_threads=threads)
    b.step(steps)
    s = b.state()
    scalars = np.stack([s[k] for k in ("theta", "px", "py", "v_theta", "v_t", "v_n")], axis=1)
    return np.concatenate([s["phi"], s["v_phi"], scalars], axis=1)


def test_info_names_the_active_and_runnable_paths():
    info = usr_gym.simd_info()
    # every path on x86-64; elsewhere the build contains the portable path alone
    x86 = platform.machine().lower() in ("x86_64", "amd64")
    assert info["compiled"] == (["portable", "avx2", "avx2x8", "avx512"] if x86 else ["portable"])
    assert "portable" in info["available"]
    assert info["path"] in info["available"]
    assert info["fastest"] in info["available"]
    assert info["lanes"] in (4, 8)
    assert info["fma"] == (info["path"] != "portable")


def test_bad_names_and_paths_the_cpu_lacks_raise_value_errors(restore_path):
    with pytest.raises(ValueError, match="portable, avx2, avx2x8, avx512"):
        usr_gym.set_simd_path("sse9")
    info = usr_gym.simd_info()
    for name in info["compiled"]:
        if name not in info["available"]:
            with pytest.raises(ValueError, match="lacks"):
                usr_gym.set_simd_path(name)


def test_each_path_is_deterministic_and_within_tolerance_of_portable(restore_path):
    usr_gym.set_simd_path("portable")
    base = _state()
    for name in usr_gym.simd_info()["available"]:
        usr_gym.set_simd_path(name)
        assert usr_gym.simd_info()["path"] == name
        a = _state(threads=1)
        np.testing.assert_array_equal(a, _state(threads=2))
        np.testing.assert_array_equal(a[:5], _state(k=5, threads=1))
        rel = np.max(np.abs(a - base)) / np.max(np.abs(base))
        assert rel <= CROSS_PATH_TOL, (name, rel)
    usr_gym.set_simd_path("auto")
    assert usr_gym.simd_info()["path"] == usr_gym.simd_info()["fastest"]


def _info_with_env(value: str) -> subprocess.CompletedProcess[str]:
    code = "import usr_gym; i = usr_gym.simd_info(); print(i['path'], i['env_error'])"
    env = dict(os.environ, USR_GYM_SIMD=value)
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )


def test_the_environment_variable_pins_the_path_and_a_bad_value_is_reported():
    out = _info_with_env("portable")
    assert out.stdout.split()[0] == "portable"
    bad = _info_with_env("sse9")
    assert "portable, avx2, avx2x8, avx512" in bad.stdout
    assert bad.stdout.split()[0] == usr_gym.simd_info()["fastest"]
