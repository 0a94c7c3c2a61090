"""lifecycle_manager: drives managed nodes through lifecycle transitions in order, as nav2's
lifecycle_manager does, over the standard ``<node>/change_state`` and ``<node>/get_state`` services.

    python -m tracked_ems.ros.lifecycle_manager [--nodes NAME ...] [--transitions configure,activate]
                                                [--timeout S]

Each transition in turn, for every node in order (the defaults: the managed nodes, inputs first, so
the EMS is the last to be configured and activated): wait for the node's service, call it. A refused
transition: one line ``lifecycle_manager: NODE: configure failed: REASON`` (the reason the node put in
its /diagnostics status when it refused), exit 1; a node that never offers its service within the
timeout: exit 1, naming it. Exit 0 when every transition succeeded. ``scripts/launch_graph.sh`` runs
it unless ``--no-autostart``. Written here because ros2cli and nav2 are not on PyPI.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.utilities import try_shutdown

from tracked_ems.errors import InputError
from tracked_ems.ros import topics
from tracked_ems.ros.overrides import MANAGED_NODES

TRANSITIONS = ("configure", "activate", "deactivate", "cleanup", "shutdown")
DEFAULT_TIMEOUT_S = 60.0
REASON_WAIT_S = 3.0  # for the refusing node's diagnostics after a refused transition (they come every 1 s)


class LifecycleClient:
    """Calls ``change_state`` / ``get_state`` of other nodes from ``node`` (spun here, by ``executor``)."""

    def __init__(self, node: Node, executor: SingleThreadedExecutor) -> None:
        self.node, self.executor = node, executor
        self._change: dict[str, Any] = {}
        self._get: dict[str, Any] = {}
        self.reasons: dict[str, str] = {}  # node -> its last diagnostics status message
        node.create_subscription(DiagnosticArray, topics.TOPIC_DIAGNOSTICS, self._on_diagnostics,
                                 topics.QOS_DIAGNOSTICS)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.reasons[str(status.name).rpartition("/")[2]] = str(status.message)

    def _until(self, future: Any, deadline: float) -> Any:
        while not future.done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
        return future.result() if future.done() else None

    def _client(self, cache: dict[str, Any], srv: Any, name: str, suffix: str, deadline: float) -> Any:
        if name not in cache:
            cache[name] = self.node.create_client(srv, f"/{name.lstrip('/')}/{suffix}")
        client = cache[name]
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                raise InputError(f"{name}: no {suffix} service (is the node running, and managed?)")
            self.executor.spin_once(timeout_sec=0.05)
        return client

    def state(self, name: str, timeout_s: float = DEFAULT_TIMEOUT_S) -> str:
        """The node's current state label (``unconfigured``, ``inactive``, ``active``, ``finalized``)."""
        deadline = time.monotonic() + timeout_s
        client = self._client(self._get, GetState, name, "get_state", deadline)
        response = self._until(client.call_async(GetState.Request()), deadline)
        if response is None:
            raise InputError(f"{name}: get_state did not answer within {timeout_s:g} s")
        return str(response.current_state.label)

    def change(self, name: str, transition: str, timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        """Trigger ``transition`` on ``name``; InputError with the node's reason when it refuses."""
        if transition not in TRANSITIONS:
            raise InputError(f"unknown transition {transition!r}, expected one of {', '.join(TRANSITIONS)}")
        deadline = time.monotonic() + timeout_s
        client = self._client(self._change, ChangeState, name, "change_state", deadline)
        while name not in self.reasons and time.monotonic() < deadline:  # its /diagnostics matched: a refusal's
            self.executor.spin_once(timeout_sec=0.05)                    # reason will reach us
        request = ChangeState.Request()
        request.transition = Transition(label=transition)
        response = self._until(client.call_async(request), deadline)
        if response is None:
            raise InputError(f"{name}: {transition} did not answer within {timeout_s:g} s")
        if not response.success:
            wait_until = time.monotonic() + REASON_WAIT_S
            while f"{transition} failed" not in self.reasons.get(name, "") and time.monotonic() < wait_until:
                self.executor.spin_once(timeout_sec=0.05)
            reason = self.reasons.get(name, "")
            said = reason.split(f"{transition} failed: ", 1)[1] if f"{transition} failed: " in reason else \
                f"refused in state {self.state(name, timeout_s)}"
            raise InputError(f"{name}: {transition} failed: {said}")


def drive(client: LifecycleClient, nodes: Sequence[str], transitions: Sequence[str], timeout_s: float) -> None:
    """Every transition in turn on every node in order; InputError at the first refusal."""
    for transition in transitions:
        for name in nodes:
            client.change(name, transition, timeout_s)


def main(args: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="lifecycle_manager", description=__doc__.split("\n\n")[0])
    parser.add_argument("--nodes", nargs="+", default=list(MANAGED_NODES), help="managed nodes, in order")
    parser.add_argument("--transitions", default="configure,activate", help="comma-separated, in order")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S, help="per node and transition, s")
    ns = parser.parse_args(args)
    rclpy.init(args=[])
    node = rclpy.create_node("lifecycle_manager")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        drive(LifecycleClient(node, executor), ns.nodes, [t.strip() for t in ns.transitions.split(",") if t.strip()],
              ns.timeout)
    except InputError as exc:
        print(f"lifecycle_manager: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    finally:
        executor.shutdown()
        node.destroy_node()  # type: ignore[no-untyped-call]
        try_shutdown()
    print(f"lifecycle_manager: {ns.transitions} done: {' '.join(ns.nodes)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
