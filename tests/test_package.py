"""The package as installed: one version number, the console script, the base install."""

from __future__ import annotations

import importlib.metadata
import re
import subprocess
import sys
from pathlib import Path

import pytest

import usr_gym
from usr_gym import cli
from usr_gym.config import tomllib

ROOT = Path(__file__).resolve().parents[1]


def _toml(path: Path) -> dict:
    with open(path, "rb") as f:
        return tomllib.load(f)


def test_one_version_everywhere():
    cargo = _toml(ROOT / "Cargo.toml")["workspace"]["package"]["version"]
    assert importlib.metadata.version("usr-gym") == usr_gym.__version__ == cargo
    assert usr_gym._core.__version__ == cargo
    project = _toml(ROOT / "pyproject.toml")["project"]
    assert "version" not in project and project["dynamic"] == ["version"]
    for crate in ("usr_core", "usr_py"):
        assert _toml(ROOT / "rust" / crate / "Cargo.toml")["package"]["version"] == {
            "workspace": True
        }


def test_changelog_has_this_version_with_a_date():
    text = (ROOT / "CHANGELOG.md").read_text()
    versions = re.findall(r"^## \[(\d+\.\d+\.\d+)\] - (\d{4}-\d{2}-\d{2})$", text, re.M)
    assert versions and versions[0][0] == usr_gym.__version__
    assert "## [Unreleased]" in text
    for section in ("### Added", "### Changed", "### Fixed"):
        assert section in text


def test_tomllib_is_the_right_parser_for_this_python():
    assert tomllib.__name__ == ("tomllib" if sys.version_info >= (3, 11) else "tomli")


def test_console_script_entry_point():
    (ep,) = [
        e for e in importlib.metadata.entry_points(group="console_scripts") if e.name == "usr-gym"
    ]
    assert ep.value == "usr_gym.cli:main"
    assert ep.load() is cli.main


def test_cli_help_lists_every_command(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("simulate", "evaluate", "reproduce", "bench", "train"):
        assert re.search(rf"^  {name}\s", out, re.M), name
    assert cli.main([]) == 2
    assert cli.main(["nope"]) == 2
    assert "unknown command 'nope'" in capsys.readouterr().err
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"usr-gym {usr_gym.__version__}"


@pytest.mark.parametrize("command", ["simulate", "evaluate", "reproduce", "bench"])
def test_cli_subcommand_help_is_the_modules(command, capsys):
    assert cli.main([command, "--help"]) == 0
    assert f"usage: python -m usr_gym.{command}" in capsys.readouterr().out


def test_cli_usage_error_is_exit_2(capsys):
    assert cli.main(["simulate", "--duration", "abc"]) == 2
    assert "invalid float value" in capsys.readouterr().err


def test_cli_simulate_runs_and_writes(tmp_path, capsys):
    out = tmp_path / "run.npz"
    assert cli.main(["simulate", "--duration", "1", "--out", str(out)]) == 0
    assert "rmse_e_s" in capsys.readouterr().out and out.is_file()


def test_cli_train_without_a_checkout(tmp_path, monkeypatch, capsys):
    # a package installed outside any checkout, run from a directory without training/
    monkeypatch.setattr(cli, "__file__", str(tmp_path / "site-packages" / "usr_gym" / "cli.py"))
    monkeypatch.chdir(tmp_path)
    assert cli.find_train_script() is None
    assert cli.main(["train", "--timesteps", "10"]) == 2
    assert "source checkout" in capsys.readouterr().err
    assert cli.main(["train", "--help"]) == 0
    assert "source checkout" in capsys.readouterr().out


def test_cli_train_finds_the_checkout_script(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # found next to the package, not through the working directory
    script = cli.find_train_script()
    if script is None:
        pytest.skip("usr_gym is not installed from a checkout (a wheel)")
    assert script == ROOT / "training" / "train_ppo.py"
    assert cli.main(["train", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: usr-gym train") and "--timesteps" in out


def test_cli_names_the_extra_of_a_missing_dependency():
    code = (
        "import sys\n"
        "sys.modules['matplotlib'] = None\n"
        "from usr_gym import cli\n"
        "sys.exit(cli.main(['reproduce', '--help']))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert p.returncode == 2
    assert "usr-gym reproduce needs matplotlib" in p.stderr
    assert 'pip install "usr-gym[plot]"' in p.stderr


def test_import_with_numpy_only_registers_nothing_that_needs_gymnasium():
    # gymnasium made unimportable, as in the base install: a None entry in sys.modules makes
    # `import gymnasium` raise ImportError and importlib.util.find_spec("gymnasium") return None
    code = (
        "import sys\n"
        "sys.modules['gymnasium'] = None\n"
        "import usr_gym\n"
        "bad = sorted(m for m in sys.modules if m.startswith(('gymnasium.', 'usr_gym.envs')))\n"
        "assert sys.modules['gymnasium'] is None and not bad, bad\n"
        "run = usr_gym.simulate(None, duration=0.5)\n"
        "sim = usr_gym.BatchSimulator(None, num_envs=2, seed=0)\n"
        "sim.step(10)\n"
        "print('ok', run['e_s'].shape)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("ok")


def _readme_install_blocks() -> list[str]:
    """The bash blocks of README's "Install from a wheel" (what scripts/test-wheel.sh runs)."""
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Install from a wheel\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^```bash\n(.*?)^```$", section, re.M | re.S)


def test_readme_install_section_is_what_the_wheel_job_runs():
    build, install = _readme_install_blocks()
    assert "maturin build --release --zig --compatibility manylinux2014" in build
    assert "maturin sdist" in build
    assert 'pip install "$(echo usr_gym-*.whl)[env]"' in install
    assert "usr-gym simulate" in install
    job = (ROOT / "scripts" / "test-wheel.sh").read_text()
    assert "readme_block 1)" in job and "readme_block 2)" in job
    assert "scripts/test-wheel.sh" in (ROOT / "scripts" / "run-tests.sh").read_text()
