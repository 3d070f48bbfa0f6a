"""Test-wide set-up: every test run talks ROS only to itself.

ROS_DOMAIN_ID is chosen per test run (from the process id) and discovery is limited to this
host, before anything imports rclpy, so parallel runs and other ROS users on the machine do
not see each other. Subprocesses started by tests inherit both variables.
"""
import os

os.environ['ROS_DOMAIN_ID'] = str(os.environ.get('AF_HEMO_TEST_DOMAIN_ID') or (os.getpid() % 100) + 1)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
# Plots in tests never need a screen.
os.environ.setdefault('MPLBACKEND', 'Agg')
