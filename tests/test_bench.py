"""The benchmark protocol, end to end through the CLI on a tiny protocol."""

from __future__ import annotations

import csv
import subprocess
import sys

from kinotamp.bench.report import markdown_table, read_paper
from kinotamp.bench.runner import COLUMNS, default_instances_dir, paper_instances
from kinotamp.cli import ExitCode

KINOTAMP = [sys.executable, "-m", "kinotamp.cli"]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*KINOTAMP, *args], capture_output=True, text=True)


def test_tiny_protocol_writes_rows_a_table_and_a_plot_and_resumes(tmp_path):
    out = tmp_path / "bench"
    args = ("bench", "--domain", "blocksworld", "--n", "3", "--instances", "2", "--methods", "ours,sequencing-first",
            "--timeout", "60", "--jobs", "2", "--out", str(out))  # fmt: skip
    p = run(*args)
    assert p.returncode == ExitCode.OK, p.stderr
    assert "ETA" in p.stderr  # progress
    with (out / "results.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and set(rows[0]) == set(COLUMNS)
    assert {r["method"] for r in rows} == {"ours", "sequencing-first"}
    assert {r["instance"] for r in rows} == {"blocksworld_pr3_1_t1", "blocksworld_pr3_1_t2"}
    for r in rows:
        assert r["success"] == "True", r
        assert float(r["planning_time_s"]) > 0 and r["mujoco"] and r["cpus"]
    table = (out / "table.md").read_text()
    assert "| kinotamp ours | 100% /" in table and "Ours (paper, GPT-4o) | 100% / 67.4 s" in table
    assert (out / "plot.png").stat().st_size > 1000
    again = run(*args)
    assert again.returncode == ExitCode.OK and "0 run now, 4 already in" in again.stdout
    with (out / "results.csv").open(newline="") as f:
        assert len(list(csv.DictReader(f))) == 4
    rep = run("bench", "report", str(out / "results.csv"), "--out", str(tmp_path / "rep"))
    assert rep.returncode == ExitCode.OK and (tmp_path / "rep" / "table.md").read_text() == table


def test_methods_that_need_an_endpoint_are_skipped_with_a_message(tmp_path, monkeypatch):
    for var in ("KINOTAMP_VLM_BASE_URL", "OPENAI_BASE_URL", "KINOTAMP_VLM_MODEL"):
        monkeypatch.delenv(var, raising=False)
    p = run("bench", "--domain", "kitchen", "--n", "3", "--instances", "1", "--methods", "llm3", "--out", str(tmp_path))
    assert p.returncode == ExitCode.BAD_INPUT
    assert "skipping llm3: it needs a model endpoint" in p.stderr and "no method left" in p.stderr
    p = run("bench", "--methods", "oracle", "--out", str(tmp_path))
    assert p.returncode == ExitCode.BAD_INPUT and "unknown method 'oracle'" in p.stderr


def test_paper_instances_are_the_default_set_with_ten_per_cell():
    for domain in ("blocksworld", "kitchen"):
        insts = paper_instances(domain, [3, 4, 5, 6], 10)
        assert len(insts) == 40
        assert all(i.problem_file.endswith(".pddl") and i.scene_file.endswith(".json") for i in insts)


def test_table_marks_cells_where_nothing_succeeded_as_timeout():
    rows = [{"method": "ours", "domain": "kitchen", "n": "4", "success": "False", "planning_time_s": "600"}]
    paper = read_paper(default_instances_dir() / "table1.csv")
    text = markdown_table(rows, paper)
    assert "| kinotamp ours | 0% / Timeout (0/1) |" in text
    assert "PDDLStream (paper) | 0% / Timeout |" in text


def test_generated_kitchen_with_extra_distractors(tmp_path):
    from kinotamp.bench.runner import generated_instances
    from kinotamp.world import load_scene

    (inst,) = generated_instances("kitchen", [6], 1, tmp_path, extra_distractors=8)
    scene = load_scene(inst.scene_file)
    assert len(scene.fixtures) == 20 and inst.name.endswith("-x8")  # 12 of the paper's layout + 8
    p = run("bench", "--extra-distractors", "3", "--out", str(tmp_path / "b"))
    assert p.returncode == ExitCode.BAD_INPUT and "--set generated --domain kitchen" in p.stderr
