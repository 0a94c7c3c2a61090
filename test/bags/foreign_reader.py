"""Read an MCAP with only ``mcap`` + ``mcap-ros2-support``: our message package, the
project and rosbags are made unimportable first, so every message must decode from
the schema embedded in the file. Prints one JSON document:
``{"messages": [{"topic", "schema", "log_time", "fields"}...]}``.

Usage: python foreign_reader.py BAG.mcap
"""

from __future__ import annotations

import json
import sys
from typing import Any

for blocked in ("tracked_ems_msgs", "tracked_ems", "rosbags", "rclpy"):
    sys.modules[blocked] = None  # type: ignore[assignment]  # import now raises ImportError

from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402


def plain(value: Any) -> Any:
    if hasattr(value, "__slots__"):
        return {name: plain(getattr(value, name)) for name in value.__slots__}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    return value


def main(path: str) -> int:
    try:
        import tracked_ems_msgs  # noqa: F401
    except ImportError:
        pass
    else:
        print("foreign_reader: tracked_ems_msgs is importable; the test would prove nothing", file=sys.stderr)
        return 3
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out.append(
                {
                    "topic": channel.topic,
                    "schema": schema.name if schema else "",
                    "encoding": schema.encoding if schema else "",
                    "log_time": message.log_time,
                    "fields": plain(decoded),
                }
            )
    json.dump({"messages": out}, sys.stdout, ensure_ascii=False)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
