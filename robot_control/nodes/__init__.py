"""rclpy adapters: declare, subscribe, convert, call the core, publish. Nothing else."""
