"""The wall time a node was free to read its input: the clock its waits for late messages are measured on.

A node that waits for one topic's message (the estimator: the cmd_vel of a joint_states sample's stamp) must
not give up while it could not have read it: inside its own long callbacks (a backlog's samples run through
the estimator in one call), or while its process was stopped or off the CPU. `FreeTime` counts only the gaps
between the node's callbacks, each at most `max_gap_s`: a process that did not run for seconds has had at
most that long to read anything.
"""

from __future__ import annotations

import math
import time

MAX_GAP_S = 0.2  # a longer gap between callbacks (the process stopped or starved) counts as this much


class FreeTime:
    """Seconds of wall time spent between callbacks (`begin` at a callback's start, `end` at its end)."""

    def __init__(self, max_gap_s: float = MAX_GAP_S) -> None:
        """Start counting now, as if a callback had just ended."""
        self.max_gap_s = max_gap_s
        self.free_s = 0.0
        self._idle_since_s = time.monotonic()

    def begin(self) -> float:
        """A callback starts: add the gap since the last one ended; returns the free time so far."""
        now = time.monotonic()
        self.free_s += min(max(now - self._idle_since_s, 0.0), self.max_gap_s)
        self._idle_since_s = math.inf  # busy until end()
        return self.free_s

    def end(self) -> None:
        """The callback ends: the node is free from now."""
        self._idle_since_s = time.monotonic()
