"""convert.path_points_from_cdr: a local path read straight from its CDR bytes gives the planner the
same PathSample, bit for bit, as the message rclpy deserialises; bytes of another layout (pose
frame ids of different lengths, big-endian, cut short) are left to rclpy (None), never misread."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from tracked_ems.errors import InputError  # noqa: E402
from tracked_ems.ros import convert  # noqa: E402

coords = st.floats(allow_nan=False, allow_infinity=False, width=64) | st.sampled_from(
    [0.0, -0.0, 1e-300, -1e300, 5e-324, math.nan, math.inf])
frames = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), max_size=12)


def _sample_or_error(msg: object) -> object:
    try:
        return convert.path_from_msg(msg)
    except InputError as exc:
        return f"InputError: {exc}"


def _same(a: object, b: object) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    assert isinstance(a, convert.PathSample) and isinstance(b, convert.PathSample)
    return (a.t_s == b.t_s and a.frame_id == b.frame_id and a.depart_t_s == b.depart_t_s
            and a.x_m.dtype == b.x_m.dtype == np.float64 and a.x_m.tobytes() == b.x_m.tobytes()
            and a.y_m.tobytes() == b.y_m.tobytes())  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(xy=st.lists(st.tuples(coords, coords), max_size=40), frame=frames, pose_frame=frames,
       sec=st.integers(0, 2**31 - 1), nanosec=st.integers(0, 999_999_999), depart_ns=st.integers(-(10**10), 10**10))
def test_cdr_view_reads_what_rclpy_deserialises(xy: list[tuple[float, float]], frame: str, pose_frame: str, sec: int,
                                               nanosec: int, depart_ns: int) -> None:
    msg = Path()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = frame
    for k, (x, y) in enumerate(xy):
        pose = PoseStamped()
        pose.header.frame_id = pose_frame
        stamp_ns = sec * 10**9 + nanosec + (depart_ns if k == 0 else 0)
        pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(min(max(stamp_ns, 0), (2**31 - 1) * 10**9), 10**9)
        pose.pose.position.x, pose.pose.position.y = x, y
        msg.poses.append(pose)
    data = serialize_message(msg)
    points = convert.path_points_from_cdr(data)
    assert points is not None
    assert _same(_sample_or_error(points), _sample_or_error(deserialize_message(data, Path)))


def _path_bytes(n: int = 5, pose_frames: list[str] | None = None) -> bytes:
    msg = convert.path_msg(np.arange(n, dtype=float), np.arange(n, dtype=float) ** 2, 12.5, "map", 14.0)
    for pose, name in zip(msg.poses, pose_frames or []):
        pose.header.frame_id = name
    return bytes(serialize_message(msg))


def test_poses_with_frame_ids_of_different_lengths_are_left_to_rclpy() -> None:
    assert convert.path_points_from_cdr(_path_bytes(4, ["map", "map", "map", "map"])) is not None
    assert convert.path_points_from_cdr(_path_bytes(4, ["map", "map", "odom", "map"])) is None
    assert convert.path_points_from_cdr(_path_bytes(4, ["map", "map", "map", "mapp"])) is None
    # same lengths, other names: the stride holds and the positions are still right
    points = convert.path_points_from_cdr(_path_bytes(4, ["map", "abc", "xyz", "odo"]))
    assert points is not None and points.y_m.tolist() == [0.0, 1.0, 4.0, 9.0]


def test_hand_read_values() -> None:
    points = convert.path_points_from_cdr(_path_bytes(3))
    assert points is not None
    assert (points.t_s, points.frame_id, points.first_pose_t_s) == (12.5, "map", 14.0)
    assert points.x_m.tolist() == [0.0, 1.0, 2.0] and points.y_m.tolist() == [0.0, 1.0, 4.0]
    assert convert.path_from_msg(points).depart_t_s == 14.0


def test_cut_short_or_big_endian_bytes_are_never_misread() -> None:
    data = _path_bytes(6)
    for cut in range(len(data)):
        assert convert.path_points_from_cdr(data[:cut]) is None, cut
    assert convert.path_points_from_cdr(b"\x00\x00" + data[2:]) is None  # big-endian encapsulation
    assert convert.path_points_from_cdr(data[:12] + b"\xff" + data[13:]) is None  # frame id length wrecked


def test_no_poses_is_refused_like_the_message() -> None:
    data = bytes(serialize_message(Path()))
    points = convert.path_points_from_cdr(data)
    assert points is not None and points.x_m.size == 0
    assert _sample_or_error(points) == _sample_or_error(deserialize_message(data, Path))
    assert str(_sample_or_error(points)).endswith("local path has 0 pose(s), needs at least 2")
