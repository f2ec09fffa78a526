from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "module",
    [
        "kinotamp",
        "kinotamp.symbolic",
        "kinotamp.domains",
        "kinotamp.domains.binding",
        "kinotamp.world",
        "kinotamp.world.scene",
        "kinotamp.motion",
        "kinotamp.motion.refine",
        "kinotamp.search",
        "kinotamp.guide",
        "kinotamp.run",
    ],
)
def test_all_resolves(module):
    mod = importlib.import_module(module)
    assert mod.__all__
    for name in mod.__all__:
        assert hasattr(mod, name), f"{module}.{name}"


@pytest.mark.slow
def test_readme_example_commands_run(tmp_path):
    """The README's example commands, run as written (from a scratch folder)."""
    text = (ROOT / "README.md").read_text()
    cmds = re.findall(r"^\$ \.venv/bin/(kinotamp .+)$", text, flags=re.M)
    assert len(cmds) >= 2
    for cmd in cmds:
        p = subprocess.run(
            [sys.executable, "-m", "kinotamp.cli", *cmd.split()[1:]],
            cwd=tmp_path,
            capture_output=True,
            text=True,
        )
        assert p.returncode == 0, (cmd, p.stderr)
    assert (tmp_path / "out/bw6/graph.json").is_file()


@pytest.mark.slow
def test_readme_python_example_runs(tmp_path):
    text = (ROOT / "README.md").read_text()
    (code,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    first, *steps = p.stdout.splitlines()
    assert first.startswith("solved ") and len(steps) == 3
    assert (tmp_path / "out/k2/problem.pddl").is_file()


def test_readme_test_command_matches_ci():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert ".venv/bin/python -m pytest -q" in readme and ".venv/bin/python -m pytest -q" in ci
    assert "bash setup.sh" in readme and "bash setup.sh" in ci
