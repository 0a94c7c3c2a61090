"""``tracked-ems replay`` on field bags other writers leave: every bag here is made in the
test by rosbags' Writer (lz4: the ``mcap`` library's, rosbags writes zstd only), under a
vehicle stack's topic names (``bag_samples.FOREIGN_NAMES``) read with ``--remap``: sqlite3
in a folder, alone or split; MCAP with zstd or lz4 chunks, split; the vehicle's own rates.
The reference bag converted to each storage replays to the setpoints it recorded."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest
from bag_samples import FOREIGN_NAMES, NS, REMAP_ARGS, Stored, foreign_field_messages, write_foreign_bag
from helpers import REPO_ROOT

from tracked_ems.bags.reader import BagReader
from tracked_ems.cli import main

pytestmark = pytest.mark.replay

pytest.importorskip("rclpy")
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

DEFAULT_BAG = REPO_ROOT / "bags" / "default_300s"
PREFIX_S = 120.0  # of the reference bag: enough steps, a few seconds per replay
Capfd = pytest.CaptureFixture[str]


def replay_here(capfd: Capfd, bag: Path, out: Path, *args: str) -> tuple[int, str, str, dict[str, Any] | None]:
    """``tracked-ems replay`` in this process: (exit code, stdout, stderr, JSON or None)."""
    capfd.readouterr()
    code = main(["replay", str(bag), "--json", str(out), *args])
    captured = capfd.readouterr()
    return code, captured.out, captured.err, json.loads(out.read_text()) if out.is_file() else None


@pytest.fixture(scope="module")
def recorded() -> tuple[list[Stored], dict[str, Any]]:
    """The reference bag's first PREFIX_S seconds as stored, under the foreign names (the
    graph's other topics as they are), and each topic's recorded QoS."""
    reader = BagReader(DEFAULT_BAG)
    end_ns = reader.start_ns + int(PREFIX_S * NS)
    messages = [(FOREIGN_NAMES.get(r.topic, r.topic), r.time_ns, r.data, r.msgtype)
                for r in reader.raw_messages(end_ns=end_ns)]  # fmt: skip
    qos = {FOREIGN_NAMES.get(t, t): info.offered_qos for t, info in reader.topics.items()}
    return messages, qos


KINDS = {
    "db3": {},
    "db3_split": {"split_at_ns": 47 * NS + NS // 2},
    "mcap_zstd": {"storage": "mcap", "compression": "zstd"},
    "mcap_zstd_split": {"storage": "mcap", "compression": "zstd", "split_at_ns": 61 * NS},
    "mcap_lz4": {"compression": "lz4"},
}


def chunk_compressions(bag: Path) -> set[str]:
    from mcap.reader import make_reader

    out: set[str] = set()
    for path in BagReader(bag).storage_paths:
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
            assert summary is not None
            out |= {c.compression for c in summary.chunk_indexes}
    return out


@pytest.mark.parametrize("kind", list(KINDS))
def test_a_foreign_bag_replays_with_remap_to_the_recorded_setpoints(
    kind: str, recorded: tuple[list[Stored], dict[str, Any]], tmp_path: Path, capfd: Capfd
) -> None:
    messages, qos = recorded
    bag = write_foreign_bag(tmp_path / kind, messages, qos=qos, **KINDS[kind])
    files = BagReader(bag).storage_paths
    assert len(files) == (2 if "split" in kind else 1)
    assert {f.suffix for f in files} == {".db3" if kind.startswith("db3") else ".mcap"}
    if kind.startswith("mcap"):
        assert chunk_compressions(bag) == {kind.split("_")[1]}  # the chunks really are compressed
    code, stdout, stderr, out = replay_here(capfd, bag, tmp_path / "out.json", *REMAP_ARGS, "--compare")
    assert code == 0, stderr[-3000:]
    assert out is not None and out["truncated"] is None
    assert out["remap"] == {theirs: ours for ours, theirs in FOREIGN_NAMES.items()} and out["remap_unused"] == {}
    c = out["compare"]
    assert c["status"] == "compared" and c["equal_within_tolerance"], json.dumps(c["first_differences"], indent=1)
    assert c["matched"] == c["recorded"] == out["metrics"]["steps"] == len(out["setpoints"]["t_s"]) >= PREFIX_S - 2
    assert out["inputs"]["/vehicle/odom"] == sum(1 for m in messages if m[0] == "/odom")
    assert sum(out["metrics"]["modes"].values()) == out["metrics"]["steps"]
    assert "setpoints equal" in stdout


def test_a_lone_db3_replays(recorded: tuple[list[Stored], dict[str, Any]], tmp_path: Path, capfd: Capfd) -> None:
    """A .db3 copied off the vehicle without its metadata.yaml."""
    folder = write_foreign_bag(tmp_path / "field", recorded[0])
    lone = tmp_path / "field.db3"
    shutil.move(next(folder.glob("*.db3")), lone)
    shutil.rmtree(folder)
    code, _stdout, stderr, out = replay_here(capfd, lone, tmp_path / "out.json", *REMAP_ARGS, "--compare")
    assert code == 0, stderr[-3000:]
    assert out is not None and out["compare"]["equal_within_tolerance"] and out["compare"]["matched"] >= PREFIX_S - 2


def test_inputs_only_at_field_rates_decide_once_per_period(tmp_path: Path, capfd: Capfd) -> None:
    """Odometry at 50 Hz, battery at 1 Hz, genset at 10 Hz, path at 1 Hz, no setpoints and no
    /clock, sqlite3: one decision per control period, MPC from the first forecast on, and
    --compare says there was nothing to compare."""
    bag = write_foreign_bag(tmp_path / "field", foreign_field_messages(30.0))
    code, stdout, stderr, out = replay_here(capfd, bag, tmp_path / "out.json", *REMAP_ARGS, "--compare")
    assert code == 0, stderr[-3000:]
    assert out is not None
    assert out["compare"] == {"status": "nothing recorded to compare", "recorded": 0,
                              "replayed": out["metrics"]["steps"], "equal_within_tolerance": None}  # fmt: skip
    assert out["remap_unused"] == {"/nav/local_plan_limits": "/planning/local_path_speed_limits",
                                   "/powertrain/genset_cmd": "/ems/genset_setpoint"}  # fmt: skip
    assert "nothing recorded to compare: the bag holds no setpoints" in stdout
    assert "note: --remap /powertrain/genset_cmd:=/ems/genset_setpoint unused" in stdout
    stamps = out["setpoints"]["t_s"]
    assert stamps == [5.0 + k for k in range(len(stamps))] and len(stamps) >= 29
    assert out["metrics"]["modes"] == {"mpc": len(stamps)} and set(out["setpoints"]["mode"]) == {"mpc"}
    assert all(len(out["setpoints"][k]) == len(stamps) for k in
               ("engine_speed_rpm", "generator_torque_nm", "genset_power_w", "mode"))  # fmt: skip
    assert out["inputs"]["/vehicle/odom"] == 1500 and out["inputs"]["/vehicle/battery"] == 30
    assert set(out["node_warnings"]) <= {"speed_planner.warnings.no path"}


def test_a_missing_topic_exits_2_with_the_remap_that_fixes_it(tmp_path: Path, capfd: Capfd) -> None:
    bag = write_foreign_bag(tmp_path / "field", foreign_field_messages(3.0))
    without_odom = [a for pair in zip(REMAP_ARGS[::2], REMAP_ARGS[1::2]) if not pair[1].startswith("/odom:=")
                    for a in pair]  # fmt: skip
    code, _stdout, stderr, out = replay_here(capfd, bag, tmp_path / "out.json", *without_odom)
    assert code == 2 and out is None
    assert stderr.splitlines() == [
        f"tracked-ems replay: error: {bag}: bag has no /vehicle/odom (nav_msgs/msg/Odometry); "
        "it has /odom of that type: --remap /odom:=/vehicle/odom"
    ]


@pytest.mark.parametrize("remap", ["/odom", "/odom:=", ":=/vehicle/odom", "/odom:=/a:=/b"])
def test_a_malformed_remap_exits_2(remap: str, tmp_path: Path, capfd: Capfd) -> None:
    code, _stdout, stderr, out = replay_here(capfd, tmp_path / "none", tmp_path / "out.json", "--remap", remap)
    assert code == 2 and out is None
    expected = f"tracked-ems replay: error: --remap {remap!r}: expected FROM:=TO (the bag's topic := ours)"
    assert stderr.splitlines() == [expected]
