"""ROS 2 nodes (pip install "quadsbs[ros]"): the controller and a simulator that speaks its topics. Nothing
else of quadsbs imports rclpy."""
