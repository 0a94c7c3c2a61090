"""ems_stack: the EMS side in one process (``launch_graph.sh --single-process``): speed_planner,
velocity_predictor, energy_planner and ems, on the same topics with the same parameters, each its
own lifecycle node (``change_state`` works as with separate processes) on one executor
(single-threaded: tracked_ems.ros.node.run_nodes says why). One interpreter, one copy of numpy
and the model: the footprint the vehicle computer pays (``tracked-ems bench``, ``footprint.*``).

ROS arguments apply to every node in the process: ``--params-file`` sections and
``-p NODE:PARAM:=VALUE`` rules are per node by name, ``-r FROM:=TO`` renames a topic for all.
"""

from __future__ import annotations

import sys

from tracked_ems.ros.node import run_nodes
from tracked_ems.ros.nodes.ems_node import EmsNode
from tracked_ems.ros.nodes.energy_planner_node import EnergyPlannerNode
from tracked_ems.ros.nodes.speed_planner_node import SpeedPlannerNode
from tracked_ems.ros.nodes.velocity_predictor_node import VelocityPredictorNode

NODES = (SpeedPlannerNode, VelocityPredictorNode, EnergyPlannerNode, EmsNode)


def main(args: list[str] | None = None) -> int:
    return run_nodes(NODES, args)


if __name__ == "__main__":
    sys.exit(main())
