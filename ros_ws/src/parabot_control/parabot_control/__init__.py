"""parabot_control: rclpy adapters around parabot_model (one node per file)."""
