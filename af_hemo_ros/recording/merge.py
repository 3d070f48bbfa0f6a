"""``af-hemo bag merge``: join recordings (split files, several bags, a killed recording's
recovered part) into one bag, one MCAP file, with a fresh metadata.yaml. ROS-free.

Messages are written in log-time order with their recorded bytes, stamps, schema, QoS and type
hash (nothing is decoded or re-serialised). The provenance is the inputs' merged af_hemo_ros
record plus ``merged_from``. Messages that appear in two inputs (the same topic, log time and
bytes, e.g. a bag given twice) are written once.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import yaml

from af_hemo_ros.recording.bag import BagRecorder
from af_hemo_ros.recording.ordered import OrderedRecording
from af_hemo_ros.recording.qos_yaml import normalize_qos_dict
from af_hemo_ros.recording.schema import MessageDefinition


@dataclass
class MergeResult:
    path: str
    files: list[str]
    messages: int
    duplicates: int
    warnings: list[str]


def _qos_profiles(text: str) -> list[dict]:
    try:
        profiles = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        profiles = []
    return [normalize_qos_dict(p) for p in profiles if isinstance(p, dict)] if isinstance(profiles, list) else []


def merge_bags(inputs: list[str], out: str) -> MergeResult:
    """Merge ``inputs`` (bag dirs / .mcap files) into the new bag directory ``out``."""
    if not inputs:
        raise ValueError('no input recording given')
    out = os.path.abspath(os.path.expanduser(out))
    for path in inputs:
        if os.path.abspath(path) == out:
            raise ValueError(f'output {out} is also an input')
    recording = OrderedRecording(inputs)
    recording.scan_all()
    provenance = recording.provenance()
    provenance['merged_from'] = ', '.join(os.path.abspath(p) for p in inputs)
    recorder = BagRecorder(os.path.dirname(out), os.path.basename(out), provenance)
    duplicates = 0
    try:
        for topic in recording.topics.values():
            definition = MessageDefinition(topic.type_name, topic.schema_encoding, topic.schema_data)
            recorder.add_topic(topic.name, topic.type_name, _qos_profiles(topic.offered_qos_profiles),
                               definition=definition if topic.schema_encoding else None,
                               type_hash_string=topic.type_hash)
        last_time, seen_at_time = None, set()
        for m in recording.messages():
            if m.log_time_ns != last_time:
                last_time, seen_at_time = m.log_time_ns, set()
            key = (m.topic, m.data)
            if key in seen_at_time:
                duplicates += 1
                continue
            seen_at_time.add(key)
            recorder.write_serialized(m.topic, m.data, m.log_time_ns)
    finally:
        recorder.close()
    return MergeResult(recorder.path, recorder.files, recorder.message_count, duplicates, recording.warnings)
