"""A BeatMetrics message crosses from one process to another on this run's isolated domain."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor

from af_hemo_msgs.msg import BeatMetrics

HELPER = Path(__file__).parent / 'helpers' / 'beat_publisher.py'


def test_environment_is_isolated():
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 0 < int(os.environ['ROS_DOMAIN_ID']) <= 101


def test_beat_metrics_cross_process_boundary():
    proc = subprocess.Popen([sys.executable, str(HELPER)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    node = rclpy.create_node('foundation_beat_subscriber', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    received = []
    node.create_subscription(BeatMetrics, 'foundation_beat', received.append, 10)
    try:
        assert proc.stdout.readline().strip() == 'ready'
        deadline = time.monotonic() + 20.0
        while len(received) < 3 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert len(received) >= 3, 'no BeatMetrics arrived from the publisher process'
        msg = received[-1]
        assert msg.rhythm == 'af' and msg.sv == 74.25 and msg.beat_index >= 1
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            raise AssertionError('publisher process ignored SIGINT')
    assert proc.returncode == 0, err
    assert 'Traceback' not in err
    assert proc.poll() is not None  # nothing left running
