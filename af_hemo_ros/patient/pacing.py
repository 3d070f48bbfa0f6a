"""The pacing clock: which simulation time should have been reached by now.

ROS-free. The node calls :meth:`PacingClock.target_ns` from one steady-clock timer and then
emits every sample up to that time, so a late timer callback costs latency, never samples, and
nothing accumulates floating-point error:

    t_sim = anchor_sim + (now_steady - t0_steady) * real_time_factor      (integer nanoseconds)

Changing the real-time factor re-anchors (``anchor_sim`` = the simulation time reached at that
instant, ``t0`` = now), so simulation time never jumps. If the simulation falls more than
``max_lag_wall_s`` of wall time behind (the machine cannot sustain the factor, or the process
was suspended), :meth:`PacingClock.rebase` lets the node drop the backlog instead of bursting.
"""
from __future__ import annotations

import time
from typing import Callable

from af_hemo_ros.timebase import NS_PER_S

RTF_RANGE = (0.1, 100.0)


class PacingClock:
    """Maps the steady clock to simulation time [ns since t_sim = 0]."""

    def __init__(self, real_time_factor: float = 1.0, now_ns: Callable[[], int] = time.monotonic_ns,
                 start_sim_ns: int = 0):
        self._now_ns = now_ns
        self._rtf = self._check(real_time_factor)
        self._t0_ns = int(now_ns())
        self._anchor_sim_ns = int(start_sim_ns)

    @staticmethod
    def _check(rtf: float) -> float:
        rtf = float(rtf)
        if not RTF_RANGE[0] <= rtf <= RTF_RANGE[1]:
            raise ValueError(f'real_time_factor must be in [{RTF_RANGE[0]:g}, {RTF_RANGE[1]:g}], got {rtf:g}')
        return rtf

    @property
    def real_time_factor(self) -> float:
        return self._rtf

    def target_ns(self, now_ns: int | None = None) -> int:
        """Simulation time that should have been reached at steady time ``now_ns`` (default now)."""
        now = self._now_ns() if now_ns is None else now_ns
        return self._anchor_sim_ns + int((now - self._t0_ns) * self._rtf)

    def set_real_time_factor(self, rtf: float) -> None:
        """Change the speed from now on, continuing from the current simulation time."""
        rtf = self._check(rtf)
        now = self._now_ns()
        self._anchor_sim_ns = self.target_ns(now)
        self._t0_ns = now
        self._rtf = rtf

    def rebase(self, sim_ns: int) -> None:
        """Declare that ``sim_ns`` is where the simulation stands now (drops a backlog)."""
        self._anchor_sim_ns = int(sim_ns)
        self._t0_ns = self._now_ns()

    def lag_wall_s(self, reached_sim_ns: int) -> float:
        """How far behind the clock the simulation is, in seconds of wall time."""
        return (self.target_ns() - reached_sim_ns) / NS_PER_S / self._rtf
