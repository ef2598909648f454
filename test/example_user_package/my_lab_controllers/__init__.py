"""A lab's own control laws on robot_control."""
