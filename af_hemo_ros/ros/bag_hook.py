"""In-process recording of the node's own messages (``record``, ``~/start_recording``).

While active, every message the node publishes on the recorded topics is also written to a
:class:`~af_hemo_ros.recording.bag.BagRecorder` at its header stamp (``epoch + t_sim``), under
its fully qualified topic name; so is every ``~/heart_rate_command`` received, at the simulation
time it arrived. No DDS round trip: nothing is lost, even far faster than real
time. ``start``/``stop`` return ``(success, message, bag path)`` and never raise for user errors.

A write that fails (disk full, I/O error) ends the recording at once; the hook keeps the cause
until the node collects it with :meth:`take_failure` (from its timer, outside any parameter
callback) and reports it: ``record`` back to false, a ``recording`` event, an error log line.
"""
from __future__ import annotations

from af_hemo_ros.ros.qos import DATA_QOS, LATCHED_QOS
from af_hemo_ros.timebase import join_ns


def _stamp_ns(msg) -> int:
    return join_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)


class RecordingHook:
    def __init__(self, node):
        self._node = node
        self._recorder = None
        self._names: dict[str, str] = {}
        self._failure: str | None = None

    @property
    def active(self) -> bool:
        return self._recorder is not None

    @property
    def path(self) -> str:
        return self._recorder.path if self._recorder is not None else ''

    def start(self, recording_dir: str, name: str, provenance: dict, topics,
              **recorder_options) -> tuple[bool, str, str]:
        """``recorder_options``: BagRecorder keywords (split_seconds, split_bytes, flush_interval_s)."""
        if self._recorder is not None:
            return False, f'already recording to {self._recorder.path}', self._recorder.path
        try:
            from af_hemo_ros.recording.bag import BagRecorder
        except ImportError as exc:   # recording is an optional part of the package
            return False, f'recording is not available: {exc}', ''
        try:
            recorder = BagRecorder(recording_dir, name or None, provenance=provenance, **recorder_options)
        except (ValueError, OSError) as exc:
            return False, f'cannot start recording: {exc}', ''
        names = {}
        for relative, msg_type in topics:
            full = self._node.resolve_topic_name(relative)
            qos = LATCHED_QOS if relative == '~/info' else DATA_QOS
            recorder.add_topic(full, msg_type, qos)
            names[relative] = full
        self._recorder, self._names = recorder, names
        return True, f'recording to {recorder.path}', recorder.path

    def write(self, relative_topic: str, msg, stamp_ns: int | None = None) -> None:
        """Write msg at stamp_ns, by default its header stamp (for header-less messages such
        as the Float64 heart-rate commands the caller passes the stamp)."""
        if self._recorder is None:
            return
        try:
            self._recorder.write(self._names[relative_topic], msg,
                                 _stamp_ns(msg) if stamp_ns is None else stamp_ns)
        except (OSError, ValueError) as exc:
            self._fail(exc)      # e.g. disk full: stop recording, keep the patient running

    def write_serialized(self, relative_topic: str, data: list[bytes], stamps_ns) -> None:
        """Write already serialized messages (e.g. a block of ~/state) at their stamps."""
        if self._recorder is None:
            return
        topic, write = self._names[relative_topic], self._recorder.write_serialized
        try:
            for raw, stamp in zip(data, stamps_ns):
                write(topic, raw, int(stamp))
        except (OSError, ValueError) as exc:
            self._fail(exc)

    def tick(self) -> None:
        """From the node's timer: flush the recording when its flush interval is due."""
        if self._recorder is None:
            return
        try:
            self._recorder.flush_if_due()
        except (OSError, ValueError) as exc:
            self._fail(exc)

    def _fail(self, exc) -> None:
        recorder, self._recorder = self._recorder, None
        try:
            recorder.close()
        except (OSError, ValueError):
            pass
        self._failure = (f'recording stopped: cannot write to {recorder.path}: {exc} '
                         f'({recorder.message_count} messages written before)')

    def take_failure(self) -> str | None:
        """Why the last recording stopped by itself (once; None if it did not)."""
        failure, self._failure = self._failure, None
        return failure

    def stop(self) -> tuple[bool, str, str]:
        if self._recorder is None:
            return False, 'not recording', ''
        recorder, self._recorder = self._recorder, None
        path, count = recorder.path, recorder.message_count
        try:
            recorder.close()
        except OSError as exc:
            return False, f'error finishing {path}: {exc}', path
        return True, f'recording finished: {path} ({count} messages)', path
