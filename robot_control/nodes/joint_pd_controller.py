"""`ros2 run robot_control joint_pd_controller`: JointPD as a node (see controller_node)."""

import sys

from robot_control.controllers import JointPD
from robot_control.nodes.controller_node import run_controller


def main(args: list[str] | None = None) -> int:
    """Spin the node until Ctrl-C."""
    return run_controller(JointPD, args)


if __name__ == '__main__':
    sys.exit(main())
