"""MCAP storage (rosbag2-identical bag folders) and reading with crash recovery.

- ``bag.BagRecorder``: the writer (rotation, metadata.yaml, provenance record).
- ``reader.RecordingReader``: read our bags or any rosbag2 MCAP; recovers truncated files.
- ``schema`` / ``qos_yaml``: rosbag2's message-definition algorithm and QoS YAML.

The recorder node lives in ``af_hemo_ros.ros.recorder_node``; ``af-hemo analyze`` in
``af_hemo_ros.analysis.analyze``. Importing this package does not import rclpy;
``BagRecorder.write`` does, lazily.
"""
from af_hemo_ros.recording.bag import BagRecorder, RecordingExistsError, header_stamp_ns, validate_bag_name
from af_hemo_ros.recording.reader import RecordingReader, RecoveryWarning

__all__ = ['BagRecorder', 'RecordingExistsError', 'RecordingReader', 'RecoveryWarning',
           'header_stamp_ns', 'validate_bag_name']
