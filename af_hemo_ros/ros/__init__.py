"""The virtual_patient ROS 2 node (rclpy): pacing, topics, parameters, services, console.

ROS-free parts (``pacing``, ``setpoints``, ``stream``) can be used and tested without rclpy;
``node`` wires them to ROS. See docs/node.md.
"""
