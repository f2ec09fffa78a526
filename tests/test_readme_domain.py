"""The "Your own domain" walkthrough of docs/domains.md (the README points to it), run exactly as
written: its files and commands are read out of the page, so the two cannot drift apart."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

PAGE = Path(__file__).resolve().parents[1] / "docs" / "domains.md"


def _section() -> str:
    text = PAGE.read_text(encoding="utf-8")
    m = re.search(r"^## Your own domain\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert m, "docs/domains.md has no '## Your own domain' section"
    return m.group(1)


def walkthrough() -> tuple[dict[str, str], list[list[str]]]:
    """The files (path -> text) and the commands (argument lists) of the walkthrough."""
    sec = _section()
    files = {
        m.group(1): m.group(2) for m in re.finditer(r"<!-- file: (\S+) -->\n```\w*\n(.*?)```", sec, re.S)
    }
    m = re.search(r"<!-- commands -->\n```console\n(.*?)```", sec, re.S)
    assert m, "the section has no commands block"
    cmds = [shlex.split(line[2:]) for line in m.group(1).splitlines() if line.startswith("$ ")]
    return files, cmds


def test_the_walkthrough_is_complete():
    files, cmds = walkthrough()
    assert set(files) == {"my-gripper/domain.pddl", "my-gripper/binding.toml", "problem.pddl", "scene.json"}
    assert [c[:2] for c in cmds] == [["kinotamp", "solve"], ["kinotamp", "replay"]]


@pytest.mark.slow
def test_readme_walkthrough_solves_and_replays(tmp_path):
    files, cmds = walkthrough()
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    outs = []
    for cmd in cmds:
        p = subprocess.run(
            [sys.executable, "-m", "kinotamp.cli", *cmd[1:]],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert p.returncode == 0, f"{' '.join(cmd)}: exit {p.returncode}\n{p.stdout}\n{p.stderr}"
        outs.append(p.stdout)
    assert re.search(r"^status\s+solved", outs[0], re.M)
    assert re.search(r"^replay\s+ok: 4 actions", outs[0], re.M)
    assert re.search(r"^verdict\s+PASSED: 4 of 4 actions", outs[1], re.M)
