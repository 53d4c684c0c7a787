"""bridge_sim on ROS 2: the node, its publisher and recorder sinks, the wind publisher,
recorder and replayer, and the one rclpy lifecycle helper they share."""
