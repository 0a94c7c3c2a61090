"""Everything rclpy: topics (names, types, QoS), message conversion, the node base, parameters
as ROS parameters, and the nodes. The core below never imports this package."""
