"""Tuning: gains found by search inside the theory's stability limits (docs/tuning.md).

A tune is a study's plan of runs (robot_control.study) plus a search over the controller's
gains (``spec``), run by Optuna with a SQLite storage, each proposal checked by the
controller's own check before anything is simulated (``search``), the trials run on the
studies' engines, and what it found written as a ROS parameter file with its evidence
(``report``). Pure: no rclpy (the ``tuner`` node drives the same search over a live graph).
"""
