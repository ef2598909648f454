"""Control laws, registered by the ROS node name that runs them."""

from robot_control.controllers.base import Controller
from robot_control.controllers.joint_pd import JointPD

CONTROLLERS: dict[str, type[Controller]] = {cls.NODE_NAME: cls for cls in (JointPD,)}

__all__ = ['CONTROLLERS', 'Controller', 'JointPD']
