"""Bag playback without ROS: which stored messages to publish and when.

The player node (:mod:`tracked_ems.nodes.bag_player_node`) publishes what
:meth:`Playback.messages` yields at :meth:`Playback.due_s` seconds of wall time after it
started, and ``/clock`` at :meth:`Playback.bag_time_ns`; here is only the arithmetic and
the checks, so it is tested without DDS. Bag time is the recorded log time (sim time
when the graph was recorded with ``use_sim_time``), so the nodes see the clock and the
header stamps they would have seen on the vehicle.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from rosbags.interfaces import Qos, QosDurability, QosReliability

from tracked_ems.bags.reader import BagReader, RawMessage
from tracked_ems.bags.topics import INPUT_TOPICS, OPTIONAL_INPUT_TOPICS

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class PlaybackOptions:
    """What to play: ``topics`` (optional inputs the bag lacks are skipped); the window
    ``[start_offset_s, end_offset_s)`` in seconds from the bag's first message
    (``end_offset_s`` None = to the end); ``rate`` (×)."""

    topics: tuple[str, ...] = INPUT_TOPICS
    start_offset_s: float = 0.0
    end_offset_s: float | None = None
    rate: float = 1.0

    def __post_init__(self) -> None:
        if not self.rate > 0:
            raise ValueError(f"playback rate must be > 0, got {self.rate}")
        if not self.start_offset_s >= 0:
            raise ValueError(f"start offset must be >= 0 s, got {self.start_offset_s}")
        if self.end_offset_s is not None and not self.end_offset_s > self.start_offset_s:
            raise ValueError(
                f"end offset {self.end_offset_s} s must be after the start offset {self.start_offset_s} s"
            )
        if not self.topics:
            raise ValueError("no topics to play")


@dataclass(frozen=True)
class TopicQos:
    """The QoS the player offers on a topic: the recorded publishers' when the bag has
    it, otherwise reliable + transient-local (compatible with every subscriber)."""

    reliable: bool
    transient_local: bool

    @classmethod
    def from_recorded(cls, offered: Sequence[Qos]) -> TopicQos:
        if not offered:
            return cls(reliable=True, transient_local=True)
        reliable = all(q.reliability != QosReliability.BEST_EFFORT for q in offered)
        transient = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)
        return cls(reliable=reliable, transient_local=transient)


class Playback:
    """The selected part of a bag, mapped onto wall time at ``options.rate``."""

    def __init__(self, reader: BagReader, options: PlaybackOptions) -> None:
        self.reader = reader
        self.options = options
        topics = reader.topics
        self.topics = tuple(t for t in options.topics if t in topics or t not in OPTIONAL_INPUT_TOPICS)
        missing = [t for t in self.topics if t not in topics]
        if missing:
            raise ValueError(
                f"{reader.path}: no topic {', '.join(missing)} in the bag (has {', '.join(sorted(topics))})"
            )
        if reader.message_count == 0:
            raise ValueError(f"{reader.path}: bag has no messages")
        self.start_ns = reader.start_ns + round(options.start_offset_s * NS_PER_S)
        self.end_ns = reader.end_ns + 1
        if options.end_offset_s is not None:
            self.end_ns = min(self.end_ns, reader.start_ns + round(options.end_offset_s * NS_PER_S))
        if self.start_ns >= self.end_ns:
            span = (reader.end_ns - reader.start_ns) / NS_PER_S
            raise ValueError(f"start offset {options.start_offset_s} s is past the bag's end ({span:.3f} s)")
        self.types = {t: topics[t].msgtype for t in self.topics}
        self.qos = {t: TopicQos.from_recorded(topics[t].offered_qos) for t in self.topics}

    @property
    def duration_s(self) -> float:
        """Bag time covered, seconds."""
        return (self.end_ns - self.start_ns) / NS_PER_S

    def messages(self) -> Iterator[RawMessage]:
        return self.reader.raw_messages(self.topics, self.start_ns, self.end_ns)

    def due_s(self, time_ns: int) -> float:
        """Wall seconds after playback start at which a message stamped ``time_ns`` is due."""
        return (time_ns - self.start_ns) / NS_PER_S / self.options.rate

    def bag_time_ns(self, elapsed_s: float) -> int:
        """Bag time reached ``elapsed_s`` wall seconds after playback start (clamped to the window)."""
        t = self.start_ns + round(elapsed_s * self.options.rate * NS_PER_S)
        return max(self.start_ns, min(t, self.end_ns))
