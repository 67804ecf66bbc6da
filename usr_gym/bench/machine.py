"""Facts about the machine a benchmark ran on, and control of numpy's BLAS threads
(threadpoolctl)."""

from __future__ import annotations

import contextlib
import os
import platform
import sys
from collections.abc import Iterator
from importlib import metadata
from typing import Any

import numpy as np
from threadpoolctl import ThreadpoolController, threadpool_limits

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
        "blas_threads_default": _blas_thread_count(),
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


def _blas_thread_count() -> int | None:
    """Threads of the BLAS numpy loaded (the largest if several are loaded; None if none is)."""
    counts = [int(i["num_threads"]) for i in ThreadpoolController().select(user_api="blas").info()]
    return max(counts) if counts else None


@contextlib.contextmanager
def blas_threads(n: int | None) -> Iterator[int | None]:
    """Run the block with numpy's BLAS limited to ``n`` threads (None: unchanged). Yields
    the thread count in effect (None if it cannot be read)."""
    old = _blas_thread_count()
    if n is None or old is None:
        yield old
        return
    with threadpool_limits(limits=int(n), user_api="blas"):
        yield _blas_thread_count()
