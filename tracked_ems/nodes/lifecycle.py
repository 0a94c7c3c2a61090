"""Process start-up shared by every node's main(): rclpy without its own signal handlers."""

from __future__ import annotations

import signal
import sys
from types import FrameType

import rclpy
from rclpy.signals import SignalHandlerOptions


def init_ros(args: list[str] | None = None) -> list[int]:
    """rclpy.init without rclpy's signal handlers; SIGINT/SIGTERM are appended to the returned list,
    which the node's loop polls so it can finish its work (flush a bag, publish a last state)."""
    rclpy.init(args=sys.argv if args is None else args, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.append(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop
