"""MCAP recording (rosbag2-identical bag folders), reading with crash recovery, offline analysis.

- ``bag.BagRecorder``: the writer (rotation, metadata.yaml, provenance record).
- ``reader.RecordingReader``: read our bags or any rosbag2 MCAP; recovers truncated files.
- ``schema`` / ``qos``: rosbag2's message-definition algorithm and QoS YAML.
- ``recorder_node``: the standalone ``recorder`` / ``af-hemo record``.
- ``analyze``: ``af-hemo analyze`` (16 variables and VCI from recorded BeatMetrics).

Importing this package does not import rclpy; ``BagRecorder.write`` does, lazily.
"""
from af_hemo_ros.recording.bag import BagRecorder, RecordingExistsError, header_stamp_ns, validate_bag_name
from af_hemo_ros.recording.reader import RecordingReader, RecoveryWarning

__all__ = ['BagRecorder', 'RecordingExistsError', 'RecordingReader', 'RecoveryWarning',
           'header_stamp_ns', 'validate_bag_name']
