"""The .pyi stubs match the compiled module."""

import ast
import inspect
from pathlib import Path

import usr_gym
from usr_gym import _core

STUB = Path(usr_gym.__file__).with_name("_core.pyi")


def stub_names():
    tree = ast.parse(STUB.read_text())
    funcs = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    classes = {
        n.name: {m.name for m in n.body if isinstance(m, ast.FunctionDef)}
        for n in tree.body
        if isinstance(n, ast.ClassDef)
    }
    return funcs, classes


def test_stub_functions_and_classes_match_module():
    funcs, classes = stub_names()
    public = {n for n in dir(_core) if not n.startswith("_")}
    mod_funcs = {n for n in public if inspect.isbuiltin(getattr(_core, n))}
    mod_classes = {n for n in public if inspect.isclass(getattr(_core, n))}
    assert funcs == mod_funcs
    assert set(classes) == mod_classes
    for cls, methods in classes.items():
        real = {n for n in dir(getattr(_core, cls)) if not n.startswith("_")}
        assert methods - {"__init__"} == real, cls


def test_py_typed_present():
    assert STUB.with_name("py.typed").exists()
