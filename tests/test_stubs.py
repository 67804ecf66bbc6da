"""The .pyi stubs match the compiled module: ``mypy.stubtest`` compares every function, class,
method and signature of ``usr_gym/_core.pyi`` with the imported ``usr_gym._core``."""

import subprocess
import sys
from pathlib import Path

import usr_gym

STUB = Path(usr_gym.__file__).with_name("_core.pyi")


def test_stubs_match_the_compiled_module():
    proc = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "usr_gym._core", "--concise"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_py_typed_present():
    assert STUB.with_name("py.typed").exists()
