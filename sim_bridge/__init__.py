"""sim_bridge: the simulated DC-motor hardware (pure core) and its ROS 2 node."""
