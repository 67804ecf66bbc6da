"""Facts about the machine a benchmark ran on, and control of numpy's BLAS threads."""

from __future__ import annotations

import contextlib
import ctypes
import os
import platform
import sys
from collections.abc import Iterator
from importlib import metadata
from typing import Any

import numpy as np

__all__ = ["blas_threads", "cpu_info", "load_average", "machine_info"]

_FLAGS = ("sse2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512vl", "hypervisor")


def cpu_info() -> dict[str, Any]:
    """Model name, vendor, family/model, clock (MHz) and a subset of the flags of CPU 0, from
    ``/proc/cpuinfo`` (empty fields where it is not available)."""
    info: dict[str, Any] = {
        "model_name": platform.processor() or platform.machine(),
        "vendor_id": "",
        "cpu_family": None,
        "model": None,
        "mhz": None,
        "flags": [],
    }
    try:
        with open("/proc/cpuinfo") as f:
            text = f.read()
    except OSError:
        return info
    first = text.split("\n\n")[0]
    fields: dict[str, str] = {}
    for line in first.splitlines():
        if ":" in line:
            k, v = line.split(":", 1)
            fields[k.strip()] = v.strip()
    info["model_name"] = fields.get("model name", info["model_name"])
    info["vendor_id"] = fields.get("vendor_id", "")
    for key, name in (("cpu family", "cpu_family"), ("model", "model")):
        with contextlib.suppress(KeyError, ValueError):
            info[name] = int(fields[key])
    with contextlib.suppress(KeyError, ValueError):
        info["mhz"] = float(fields["cpu MHz"])
    flags = set(fields.get("flags", "").split())
    info["flags"] = [f for f in _FLAGS if f in flags]
    return info


def load_average() -> list[float]:
    """1, 5 and 15 minute load averages (empty if unavailable)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def machine_info() -> dict[str, Any]:
    """CPU, core counts, software versions and BLAS threading of this process."""
    import usr_gym

    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = os.cpu_count()
    return {
        "cpu": cpu_info(),
        "nproc": os.cpu_count(),
        "usable_cpus": affinity,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "numpy": np.__version__,
        "usr_gym": usr_gym.__version__,
        "core_extension": _core_build(),
        "simd": usr_gym.simd_info(),
        "gymnasium": _version("gymnasium"),
        "stable_baselines3": _version("stable-baselines3"),
        "torch": _version("torch"),
        "blas_threads_default": _Blas.get().get_threads(),
        "env": {
            k: os.environ[k]
            for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
            if k in os.environ
        },
    }


def _core_build() -> dict[str, Any]:
    """Path, size and modification time of the compiled ``usr_gym._core`` (identifies the build
    that was measured)."""
    import datetime

    from usr_gym import _core

    path = getattr(_core, "__file__", None)
    if not path:
        return {}
    st = os.stat(path)
    mtime = datetime.datetime.fromtimestamp(st.st_mtime, tz=datetime.timezone.utc)
    return {"file": os.path.basename(path), "bytes": st.st_size, "mtime_utc": mtime.isoformat()}


class _Blas:
    """numpy's OpenBLAS, reached through ctypes (no threadpoolctl needed)."""

    _inst: _Blas | None = None

    def __init__(self) -> None:
        self._set: Any = None
        self._get: Any = None
        try:
            with open("/proc/self/maps") as f:
                libs = sorted(
                    {ln.split()[-1] for ln in f if "openblas" in ln.lower() and "/" in ln}
                )
        except OSError:
            libs = []
        for path in libs:
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for suffix in (
                "scipy_openblas_%s_num_threads64_",
                "openblas_%s_num_threads64_",
                "openblas_%s_num_threads",
            ):
                s, g = suffix % "set", suffix % "get"
                if hasattr(lib, s) and hasattr(lib, g):
                    self._set, self._get = getattr(lib, s), getattr(lib, g)
                    self._set.argtypes = [ctypes.c_int]
                    return

    @classmethod
    def get(cls) -> _Blas:
        if cls._inst is None:
            cls._inst = cls()
        return cls._inst

    def get_threads(self) -> int | None:
        return int(self._get()) if self._get is not None else None

    def set_threads(self, n: int) -> bool:
        if self._set is None:
            return False
        self._set(int(n))
        return True


@contextlib.contextmanager
def blas_threads(n: int | None) -> Iterator[int | None]:
    """Run the block with numpy's OpenBLAS limited to ``n`` threads (None: unchanged). Yields
    the thread count in effect (None if it cannot be read)."""
    blas = _Blas.get()
    old = blas.get_threads()
    if n is None or old is None:
        yield old
        return
    blas.set_threads(n)
    try:
        yield blas.get_threads()
    finally:
        blas.set_threads(old)
