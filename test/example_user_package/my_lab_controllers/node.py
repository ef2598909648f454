"""``ros2 run my_lab_controllers friction_pd_controller``: the law as a node (robot_control's)."""

import sys

from robot_control.nodes.controller_node import run_controller

from my_lab_controllers.friction_pd import FrictionCompensatedPD


def main(args: list[str] | None = None) -> int:
    """Spin the node until Ctrl-C."""
    return run_controller(FrictionCompensatedPD, args)


if __name__ == '__main__':
    sys.exit(main())
