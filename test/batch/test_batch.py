"""``tracked-ems batch`` on a real Ray runtime: embedded, and a two-node cluster on this machine
(Ray's own ``ray.cluster_utils.Cluster``, joined with ``--address``).

Six bags (the reference bag's first 20 s under a vehicle stack's names, in five storages, and one
corrupt bag): five done, one failed with its one-line error; resumed, nothing runs again; every
row equals ``tracked-ems replay`` run on that bag alone; the cluster gives the same rows. A worker
killed mid-task is retried once, then reported; an evaluate task's rows equal ``tracked-ems
evaluate``'s table bit for bit."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from bag_samples import FOREIGN_NAMES, NS, REMAP_ARGS, Stored, write_foreign_bag
from helpers import REPO_ROOT, TEST_DIR, process_env

from tracked_ems.bags.reader import BagReader
from tracked_ems.batch.tasks import COLUMNS, Setting, Task, TaskResult
from tracked_ems.cli import main

pytestmark = [pytest.mark.slow, pytest.mark.replay]
pytest.importorskip("ray")

DEFAULT_BAG = REPO_ROOT / "bags" / "default_300s"
PREFIX_S = 20.0
KINDS = {"a_db3": {}, "b_db3_split": {"split_at_ns": 11 * NS},
         "c_mcap_zstd": {"storage": "mcap", "compression": "zstd"}, "d_mcap_lz4": {"compression": "lz4"},
         "e_mcap": {"storage": "mcap"}}
REMAP = {theirs: ours for ours, theirs in FOREIGN_NAMES.items()}


@pytest.fixture(scope="module")
def prefix() -> list[Stored]:
    reader = BagReader(DEFAULT_BAG)
    end_ns = reader.start_ns + int(PREFIX_S * NS)
    return [(FOREIGN_NAMES.get(r.topic, r.topic), r.time_ns, r.data, r.msgtype)
            for r in reader.raw_messages(end_ns=end_ns)]


@pytest.fixture(scope="module")
def bags(prefix: list[Stored], tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("fleet")
    for name, kind in KINDS.items():
        write_foreign_bag(folder / name, prefix, **kind)
    (folder / "f_corrupt").mkdir()
    (folder / "f_corrupt" / "f_corrupt.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 8)
    return folder


def batch(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-c", "import sys; from tracked_ems.cli import main; sys.exit(main(sys.argv[1:]))"]
    return subprocess.run([*command, "batch", *args], env=process_env(),
                          capture_output=True, text=True, timeout=timeout, check=False)


def rows_of(path: Path) -> list[dict[str, Any]]:
    return sorted(json.loads(path.read_text())["rows"], key=lambda r: (r["input"], r["setting"], r["strategy"]))


def without_wall(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


@pytest.fixture(scope="module")
def embedded(bags: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess[str]]:
    out = tmp_path_factory.mktemp("embedded") / "rows.json"
    done = batch("--bags", str(bags), *REMAP_ARGS, "--workers", "2", "--json", str(out),
                 "--csv", str(out.with_suffix(".csv")))
    return out, done


Run = tuple[Path, subprocess.CompletedProcess[str]]


def test_six_tasks_one_corrupt_bag_five_done_one_failed(embedded: Run) -> None:
    out, done = embedded
    assert done.returncode == 1, done.stderr[-3000:]  # 1: a task failed (its row says why)
    rows = rows_of(out)
    assert [r["status"] for r in rows] == ["done"] * 5 + ["failed"]
    failed = rows[-1]
    assert Path(failed["input"]).name == "f_corrupt" and failed["error"] and "\n" not in failed["error"]
    assert "f_corrupt" in failed["error"] and "Traceback" not in done.stderr
    assert all(r["setpoints"] == 20 and r["modes"] == "mpc:20" and r["error"] == "" for r in rows[:5])
    assert all(set(r) == set(COLUMNS) for r in rows)
    assert "failed: 1" in done.stdout and "ems" in done.stdout  # the summary table
    with out.with_suffix(".csv").open() as f:
        table = list(csv.DictReader(f))
    assert tuple(table[0]) == COLUMNS and len(table) == 6
    by_input = {r["input"]: r for r in table}
    for r in rows:
        assert float(by_input[r["input"]]["wall_s"]) == r["wall_s"]  # the CSV holds the JSON's values exactly


def test_resumed_it_runs_nothing_again(embedded: tuple[Path, subprocess.CompletedProcess[str]], bags: Path) -> None:
    out, _ = embedded
    before = rows_of(out)
    again = batch("--bags", str(bags), *REMAP_ARGS, "--resume", "--json", str(out), timeout=60.0)
    assert again.returncode == 1
    assert "6 already done" in again.stderr and "Ray" not in again.stderr
    assert rows_of(out) == before  # wall times included: nothing ran


def test_each_row_equals_replay_run_alone(embedded: tuple[Path, subprocess.CompletedProcess[str]], tmp_path: Path,
                                          capfd: pytest.CaptureFixture[str]) -> None:
    from tracked_ems.batch.tasks import modes_text

    out, _ = embedded
    for r in rows_of(out)[:5]:
        alone = tmp_path / f"{Path(r['input']).name}.json"
        assert main(["replay", r["input"], *REMAP_ARGS, "--json", str(alone)]) == 0, capfd.readouterr().err
        replayed = json.loads(alone.read_text())
        assert r["setpoints"] == replayed["metrics"]["steps"]
        assert r["modes"] == modes_text(replayed["metrics"]["modes"])


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    from ray.cluster_utils import Cluster

    two = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    two.add_node(num_cpus=1)
    two.wait_for_nodes()
    try:
        yield two.address
    finally:
        two.shutdown()


def test_a_two_node_cluster_gives_the_same_rows(embedded: tuple[Path, subprocess.CompletedProcess[str]], bags: Path,
                                                cluster: str, tmp_path: Path) -> None:
    out = tmp_path / "cluster.json"
    done = batch("--bags", str(bags), *REMAP_ARGS, "--address", cluster, "--json", str(out))
    assert done.returncode == 1, done.stderr[-3000:]
    meta = json.loads(out.read_text())
    assert meta["ray_nodes"] == 2 and meta["workers"] == 2 and meta["address"] == cluster
    assert without_wall(rows_of(out)) == without_wall(rows_of(embedded[0]))


def test_a_killed_worker_is_retried_once_then_reported(bags: Path, cluster: str, tmp_path: Path,
                                                       capfd: pytest.CaptureFixture[str]) -> None:
    """From this process on the two-node cluster, with a setup hook that kills the worker
    (test/batch_faults.py). The evaluate task beside them: its rows equal ``tracked-ems evaluate``
    on the same bag, every figure exactly."""
    from tracked_ems.batch.runner import RayRunner

    for name in ("kill_once", "kill_always"):
        shutil.copytree(bags / "a_db3", tmp_path / name)
    marks = tmp_path / "marks"
    marks.mkdir()
    remap = tuple(sorted(REMAP.items()))
    tasks = [Task("replay", str(tmp_path / "kill_once"), Setting(), remap),
             Task("replay", str(tmp_path / "kill_always"), Setting(), remap),
             Task("evaluate", str(bags / "c_mcap_zstd"), Setting(), remap)]
    results: list[TaskResult] = []
    env = {"worker_process_setup_hook": "batch_faults.install",
           "env_vars": {"BATCH_FAULTS_DIR": str(marks), "PYTHONPATH": str(TEST_DIR)}}
    with RayRunner(workers=2, address=cluster, runtime_env=env) as runner:
        runner.run(tasks, results.append)
    rows = {Path(r.task.input).name: r.rows for r in results}
    assert (marks / "kill_once.attempted").exists()
    assert [r["status"] for r in rows["kill_once"]] == ["done"] and rows["kill_once"][0]["setpoints"] == 20
    (died,) = rows["kill_always"]
    assert died["status"] == "failed" and died["error"].startswith("worker died (2 attempts)")
    evaluated = tmp_path / "evaluate.json"
    assert main(["evaluate", "--scenario", str(bags / "c_mcap_zstd"), *REMAP_ARGS, "--json", str(evaluated)]) == 0
    table = json.loads(evaluated.read_text())["scenarios"]["c_mcap_zstd"]["strategies"]
    assert {r["strategy"] for r in rows["c_mcap_zstd"]} == set(table)
    for r in rows["c_mcap_zstd"]:
        expected = table[r["strategy"]]
        for key in ("fuel_g", "fuel_equiv_g", "soc_final", "gap_to_dp_exact_pct", "gap_closed_pct"):
            assert r[key] == expected[key] or (r[key] != r[key] and expected[key] is None), (r["strategy"], key)
