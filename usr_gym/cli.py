"""The ``usr-gym`` console script: one entry point, one subcommand per job.

``usr-gym simulate | evaluate | reproduce | bench | train [ARGS...]`` runs the same ``main()`` as
``python -m usr_gym.simulate`` (``.evaluate``, ``.reproduce``, ``.bench``) with ``ARGS``; each
subcommand's ``--help`` is that module's (its usage line names the ``python -m`` form, which
takes the same arguments).

``usr-gym train`` runs ``training/train_ppo.py``. The training scripts are part of the source
checkout, not of the wheel (they write runs, read the experiment layout and are run from the
checkout), so ``train`` looks for ``training/train_ppo.py`` next to the installed package (an
editable install from a checkout), then under the current directory; without a checkout it
prints where to get one and exits with status 2.

A subcommand whose optional dependency is missing (matplotlib for ``reproduce``, gymnasium for
``evaluate``, ...) names the extra that installs it and exits with status 2.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

# subcommand -> (module whose main(argv) it runs, one-line description)
COMMANDS: dict[str, tuple[str, str]] = {
    "simulate": ("usr_gym.simulate", "simulate one robot and record its time series"),
    "evaluate": ("usr_gym.evaluate", "evaluate a policy under each low-level controller"),
    "reproduce": ("usr_gym.reproduce", "reproduce the paper's Tables 5-7 and figures"),
    "bench": ("usr_gym.bench", "measure robot-steps/s, scaling, the numpy anchor, PPO share"),
    "train": ("training/train_ppo.py", "train PPO (stable-baselines3; needs a source checkout)"),
}

TRAIN_SCRIPT = Path("training") / "train_ppo.py"

# optional dependency (top-level module) -> the extra of pyproject.toml that installs it
EXTRAS: dict[str, str] = {
    "gymnasium": "env",
    "moviepy": "env",
    "matplotlib": "plot",
    "stable_baselines3": "train",
    "torch": "train",
    "tensorboard": "train",
    "ray": "ray",
}


def _usage() -> str:
    from . import __version__

    width = max(map(len, COMMANDS))
    lines = [
        "usage: usr-gym [-h] [--version] COMMAND [ARGS...]",
        "",
        f"usr-gym {__version__}: batch simulator of underwater snake robots (Shi, Liu, Han 2026).",
        "",
        "commands:",
        *(f"  {name:<{width}}  {desc}" for name, (_, desc) in COMMANDS.items()),
        "",
        "`usr-gym COMMAND --help` describes a command's arguments;",
        "`python -m usr_gym.COMMAND ARGS` is the same as `usr-gym COMMAND ARGS` (not for train).",
    ]
    return "\n".join(lines)


def find_train_script() -> Path | None:
    """``training/train_ppo.py`` of the source checkout this package runs from, if any.

    Looked up next to the package directory (an editable install, or ``PYTHONPATH`` pointing
    into a checkout), then under the current working directory.
    """
    package_root = Path(__file__).resolve().parent.parent
    for base in (package_root, Path.cwd()):
        script = base / TRAIN_SCRIPT
        if script.is_file():
            return script
    return None


def _train_main(script: Path) -> Callable[[list[str]], int]:
    spec = importlib.util.spec_from_file_location("usr_gym_train_ppo", script)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main


def _no_checkout(argv: Sequence[str]) -> int:
    help_only = any(a in ("-h", "--help") for a in argv)
    print(
        "usage: usr-gym train [ARGS...]\n\n"
        "usr-gym train runs training/train_ppo.py, which is part of the source checkout and not "
        "of the wheel;\nno checkout was found next to the installed package or under the "
        f"current directory ({Path.cwd()}).\n"
        "Clone the repository and run `bash scripts/setup.sh` there (it installs the package "
        'in editable mode with the "train" extra), then run `usr-gym train --help` or\n'
        "`python training/train_ppo.py --help` from the checkout.",
        file=sys.stdout if help_only else sys.stderr,
    )
    return 0 if help_only else 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``usr-gym COMMAND ARGS...``; returns the process exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0 if args else 2
    if args[0] == "--version":
        from . import __version__

        print(f"usr-gym {__version__}")
        return 0
    command, rest = args[0], args[1:]
    if command not in COMMANDS:
        print(f"{_usage()}\n\nusr-gym: unknown command {command!r}", file=sys.stderr)
        return 2
    argv0 = sys.argv[0]
    sys.argv[0] = f"usr-gym {command}"  # the usage line of a parser without its own prog
    try:
        if command == "train":
            script = find_train_script()
            if script is None:
                return _no_checkout(rest)
            run = _train_main(script)
        else:
            run = importlib.import_module(COMMANDS[command][0]).main
        status = run(rest)
    except SystemExit as e:  # argparse's --help and usage errors
        code = e.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except ModuleNotFoundError as e:
        missing = (e.name or "").split(".")[0]
        if missing not in EXTRAS:
            raise
        print(
            f"usr-gym {command} needs {missing}, which is not installed: "
            f'pip install "usr-gym[{EXTRAS[missing]}]" (or add the extra to your install)',
            file=sys.stderr,
        )
        return 2
    finally:
        sys.argv[0] = argv0
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())
