"""The Ray executor for real: Ray runtimes started on this machine (2 CPUs, bound to 127.0.0.1) and
shut down after; no mock of Ray."""

from __future__ import annotations

import csv
import json
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import ray

from kinotamp.bench.errors import BenchError
from kinotamp.bench.executors import RayExecutor
from kinotamp.bench.procs import kill_tree
from kinotamp.bench.runner import default_instances_dir
from kinotamp.cli import ExitCode

pytestmark = pytest.mark.slow  # the whole module: see the README's fast tier

KINOTAMP = [sys.executable, "-m", "kinotamp.cli"]
SAME = (
    "success",
    "status",
    "nodes",
    "refinements",
    "retries",
    "backtracks",
    "actions",
    "replay_ok",
    "config_hash",
    "commit",
    "kinotamp",
)
HEAD = """import sys, ray
ctx = ray.init(address="local", num_cpus=2, _node_ip_address="127.0.0.1", include_dashboard=False,
               logging_level="ERROR", log_to_driver=False, object_store_memory=200 * 1024**2)
print(ctx.address_info["gcs_address"], flush=True)
sys.stdin.read()
ray.shutdown()
"""


def run(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([*KINOTAMP, *args], capture_output=True, text=True, timeout=timeout)


def rows_of(out: Path) -> dict[tuple, dict]:
    with (out / "results.csv").open(newline="") as f:
        return {(r["instance"], r["method"]): r for r in csv.DictReader(f)}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster():
    """A running Ray head on 127.0.0.1 with 2 CPUs, in a process of its own: its GCS address."""
    head = subprocess.Popen(
        [sys.executable, "-c", HEAD],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        address = head.stdout.readline().strip()
        assert address.startswith("127.0.0.1:"), address
        yield address
    finally:
        head.stdin.close()
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            kill_tree(head.pid)
            head.wait(timeout=10)


def test_a_sweep_on_a_local_ray_runtime_gives_the_local_executors_rows(tmp_path):
    common = (
        "bench",
        "--domain",
        "blocksworld",
        "--n",
        "3",
        "--instances",
        "3",
        "--methods",
        "ours",
        "--timeout",
        "60",
        "--jobs",
        "2",
    )
    local = run(*common, "--out", str(tmp_path / "local"))
    assert local.returncode == ExitCode.OK, local.stderr
    p = run(*common, "--executor", "ray", "--out", str(tmp_path / "ray"))
    assert p.returncode == ExitCode.OK, p.stderr
    assert "on Ray local runtime" in p.stderr and "ETA" in p.stderr and "3 run now" in p.stdout
    a, b = rows_of(tmp_path / "local"), rows_of(tmp_path / "ray")
    assert len(a) == 3 and a.keys() == b.keys()
    for key in a:
        assert {c: a[key][c] for c in SAME} == {c: b[key][c] for c in SAME}, key
        assert a[key]["success"] == "True" and (a[key]["executor"], b[key]["executor"]) == ("local", "ray")
        assert (tmp_path / "ray" / b[key]["run_dir"] / "tree.json").is_file()
    assert not ray.is_initialized()


def test_a_sweep_on_an_existing_cluster_by_address_with_a_crashing_trial(tmp_path, cluster):
    """Two trials on a cluster given by --address: one plans, one crashes its worker (a scene file
    that is not a scene); both give rows, and the sweep resumes."""
    paper = default_instances_dir() / "blocksworld"
    inst = tmp_path / "instances" / "blocksworld"
    (inst / "problems").mkdir(parents=True)
    (inst / "scenes").mkdir()
    index = json.loads((paper / "index.json").read_text())[:2]
    for e in index:
        shutil.copyfile(paper / e["problem"], inst / e["problem"])
        shutil.copyfile(paper / e["scene"], inst / e["scene"])
    (inst / index[1]["scene"]).write_text("{}")
    shutil.copyfile(paper / "domain.pddl", inst / "domain.pddl")
    (inst / "index.json").write_text(json.dumps(index))
    out = tmp_path / "b"
    args = (
        "bench",
        "--domain",
        "blocksworld",
        "--n",
        "3",
        "--instances",
        "2",
        "--methods",
        "sequencing-first",
        "--instances-dir",
        str(tmp_path / "instances"),
        "--timeout",
        "60",
        "--executor",
        "ray",
        "--address",
        cluster,
        "--out",
        str(out),
    )
    p = run(*args)
    assert p.returncode == ExitCode.OK, p.stderr
    assert f"on Ray cluster at {cluster}" in p.stderr
    rows = rows_of(out)
    good, bad = rows[(index[0]["name"], "sequencing-first")], rows[(index[1]["name"], "sequencing-first")]
    assert good["success"] == "True" and good["executor"] == "ray"
    assert (out / good["run_dir"] / "solution.json").is_file()
    assert bad["success"] == "False" and bad["status"] == "error" and bad["commit"] == good["commit"]
    assert bad["detail"].startswith("worker exited with code 1: ") and "scene" in bad["detail"]
    assert "failed: error 1" in (out / "table.md").read_text()
    assert "0 run now, 2 already in" in run(*args).stdout  # resumes on the cluster too


def test_an_unreachable_address_is_a_one_line_error_in_seconds(tmp_path):
    t = time.perf_counter()
    p = run(
        "bench",
        "--executor",
        "ray",
        "--address",
        f"127.0.0.1:{free_port()}",
        "--out",
        str(tmp_path),
        timeout=60,
    )
    assert time.perf_counter() - t < 30
    assert p.returncode == ExitCode.BAD_INPUT
    (line,) = p.stderr.strip().splitlines()
    assert "--address 127.0.0.1:" in line and "cannot reach" in line and "ray start --head" in line
    assert not (tmp_path / "results.csv").exists()


def test_an_address_that_is_not_a_ray_cluster_is_refused_within_the_limit():
    with socket.socket() as s:  # accepts connections, never answers
        s.bind(("127.0.0.1", 0))
        s.listen()
        t = time.perf_counter()
        with pytest.raises(
            BenchError, match=r"--address 127\.0\.0\.1:\d+: (no Ray cluster answered|cannot connect)"
        ):
            RayExecutor(f"127.0.0.1:{s.getsockname()[1]}", connect_timeout=5)
        assert time.perf_counter() - t < 15
    assert not ray.is_initialized()


def test_ray_not_installed_is_a_one_line_error_with_the_install_command(tmp_path):
    code = (
        "import sys; sys.modules['ray'] = None; from kinotamp.cli import main; "
        f"sys.exit(main(['bench', '--executor', 'ray', '--out', {str(tmp_path)!r}]))"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == ExitCode.BAD_INPUT
    (line,) = p.stderr.strip().splitlines()
    assert "Ray is not installed" in line and "pip install -e '.[ray]'" in line
