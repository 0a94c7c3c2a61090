"""What offline replay feeds the graph: local paths read straight from their CDR bytes
(replay.offline.CDR_VIEWS) give the planner what rclpy's message gives it, on the bundled bags
and where the bytes have another layout (then rclpy decodes them)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import REPO_ROOT

pytestmark = pytest.mark.replay

pytest.importorskip("rclpy")
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

from nav_msgs.msg import Path  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from tracked_ems.bags.reader import BagReader, RawMessage  # noqa: E402
from tracked_ems.replay.headless import HeadlessGraph  # noqa: E402
from tracked_ems.replay.offline import CDR_VIEWS, decode_input  # noqa: E402
from tracked_ems.ros import convert  # noqa: E402
from tracked_ems.ros.topics import TOPIC_PATH  # noqa: E402

BAGS = sorted(p for p in (REPO_ROOT / "bags").iterdir() if (p / "metadata.yaml").is_file())


@pytest.mark.parametrize("bag", BAGS, ids=lambda p: p.name)
def test_bundled_paths_are_read_from_cdr_as_rclpy_reads_them(bag: object) -> None:
    n = 0
    for raw in BagReader(bag).raw_messages([TOPIC_PATH]):  # type: ignore[arg-type]
        fed = decode_input(raw, Path, bag)
        assert isinstance(fed, convert.PathPoints)
        a, b = convert.path_from_msg(fed), convert.path_from_msg(deserialize_message(raw.data, Path))
        assert (a.t_s, a.frame_id, a.depart_t_s) == (b.t_s, b.frame_id, b.depart_t_s)
        assert a.x_m.tobytes() == b.x_m.tobytes() and a.y_m.tobytes() == b.y_m.tobytes()
        n += 1
    assert n > 10


def test_a_path_of_another_layout_is_decoded_by_rclpy() -> None:
    msg = convert.path_msg(np.arange(4.0), np.zeros(4), 3.0, "map")
    msg.poses[2].header.frame_id = "odom"  # another length: no single stride
    raw = RawMessage(TOPIC_PATH, 3_000_000_000, bytes(serialize_message(msg)), "nav_msgs/msg/Path")
    fed = decode_input(raw, Path, "bag")
    assert isinstance(fed, Path)
    assert convert.path_from_msg(fed).x_m.tolist() == [0.0, 1.0, 2.0, 3.0]


def test_every_subscriber_of_a_viewed_topic_reads_it_through_convert() -> None:
    """A CDR view stands in for the message only where the subscribing callbacks take it: today the
    speed planner's on_path alone subscribes the local path (a new subscriber must take PathPoints)."""
    with HeadlessGraph() as graph:
        for topic in CDR_VIEWS:
            owners = [node.get_name() for node in graph.nodes for sub in node.subscriptions
                      if sub.topic_name == topic]  # fmt: skip
            assert owners == ["speed_planner"], (topic, owners)
