"""ROS 2 (rclpy) adapters: the virtual_patient node, the standalone recorder, message conversion.

The ROS-free parts the node drives live in ``af_hemo_ros.patient``; storage in
``af_hemo_ros.recording``. See docs/node.md.
"""
