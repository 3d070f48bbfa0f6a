"""Subprocess used by test_foundation_pubsub: publishes BeatMetrics until it is told to stop."""
import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from af_hemo_msgs.msg import BeatMetrics


def main():
    rclpy.init()
    node = rclpy.create_node('foundation_beat_publisher')
    pub = node.create_publisher(BeatMetrics, 'foundation_beat', 10)
    count = 0

    def tick():
        nonlocal count
        count += 1
        pub.publish(BeatMetrics(beat_index=count, rr_s=0.857, heart_rate_bpm=70.0,
                                sv=74.25, co=5.2, rhythm='af'))

    node.create_timer(0.05, tick)
    print('ready', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
