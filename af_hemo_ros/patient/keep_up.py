"""Does the simulation keep up with the requested real-time factor? ROS-free.

The node feeds :meth:`KeepUpMonitor.update` once per tick with the wall (steady) time and the
simulation time reached. Over consecutive windows of ``window_wall_s`` of wall time the
monitor measures the achieved factor (simulated / wall seconds). When a window falls below
``threshold`` x the requested factor it reports ``'behind'`` once, and ``'recovered'`` once a
later window reaches it again, so the node can say so (an event, a console line) without
repeating itself every tick. Changing the requested factor starts a new window and a new
judgement (the change itself is announced by the node's `parameter` event).
"""
from __future__ import annotations

from dataclasses import dataclass

from af_hemo_ros.timebase import NS_PER_S
DEFAULT_WINDOW_WALL_S = 5.0
DEFAULT_THRESHOLD = 0.9       # achieved / requested below this: "cannot keep up"


@dataclass(frozen=True)
class KeepUpChange:
    state: str                  # 'behind' | 'recovered'
    requested: float            # real-time factor asked for
    achieved: float             # over the last window
    window_wall_s: float


class KeepUpMonitor:
    def __init__(self, window_wall_s: float = DEFAULT_WINDOW_WALL_S,
                 threshold: float = DEFAULT_THRESHOLD):
        if not window_wall_s > 0 or not 0 < threshold <= 1:
            raise ValueError('window_wall_s must be > 0 and threshold in (0, 1]')
        self.window_ns = int(window_wall_s * NS_PER_S)
        self.threshold = threshold
        self.behind = False
        self._start: tuple[int, int] | None = None     # (wall ns, sim ns) at window start
        self._rtf: float | None = None

    def update(self, wall_ns: int, sim_ns: int, requested_rtf: float) -> KeepUpChange | None:
        """Report a change of keeping up, if the window that just ended shows one."""
        if self._start is None or requested_rtf != self._rtf:
            # a new request is judged afresh (it gets its own "cannot keep up", with its figure)
            self._start, self._rtf, self.behind = (wall_ns, sim_ns), requested_rtf, False
            return None
        wall0, sim0 = self._start
        if wall_ns - wall0 < self.window_ns:
            return None
        self._start = (wall_ns, sim_ns)
        achieved = (sim_ns - sim0) / (wall_ns - wall0)
        short = achieved < self.threshold * requested_rtf
        if short == self.behind:
            return None
        self.behind = short
        return KeepUpChange('behind' if short else 'recovered', requested_rtf, achieved,
                            (wall_ns - wall0) / NS_PER_S)
