"""Log lines of conditions that repeat (a robot idling, a command late every step): rate-limited and counted.

rclpy's `throttle_duration_sec` logs a condition that lasts once per period for ever (an idle robot's
"cmd_vel timed out" 65 times in 150 s). `RepeatedLog` logs it at once, then after growing gaps
(`first_gap_s`, times `factor` each time, at most `max_gap_s`), each line saying how often it came since
the previous one and in all; `clear()` (the condition ended) makes the next occurrence log at once again.
"""

from __future__ import annotations

import time
from collections.abc import Callable

FIRST_GAP_S = 10.0
FACTOR = 4.0
MAX_GAP_S = 600.0


class RepeatedLog:
    """One condition's log lines: the first at once, the repeats after growing gaps, with their counts."""

    def __init__(self, log: Callable[[str], object], text: str, *, first_gap_s: float = FIRST_GAP_S,
                 factor: float = FACTOR, max_gap_s: float = MAX_GAP_S) -> None:
        """`log`: a logger's method (e.g. node.get_logger().warning); `text`: what the line says."""
        self.log = log
        self.text = text
        self.first_gap_s, self.factor, self.max_gap_s = first_gap_s, factor, max_gap_s
        self.total = 0  # occurrences in all
        self.since = 0  # occurrences since the last line
        self.lines = 0  # lines logged
        self._gap_s = first_gap_s
        self._last_s: float | None = None  # time of the last line; None: the next occurrence logs at once

    def __call__(self, now_s: float | None = None, detail: str = '') -> bool:
        """One occurrence at `now_s` (seconds on any clock; default monotonic). True if a line was logged."""
        now_s = time.monotonic() if now_s is None else now_s
        self.total += 1
        self.since += 1
        if self._last_s is not None and now_s - self._last_s < self._gap_s:
            return False
        text = self.text + (f' ({detail})' if detail else '')
        if self._last_s is not None:
            text += f' [{self.since} times in the last {now_s - self._last_s:.0f} s, {self.total} in all]'
            self._gap_s = min(self._gap_s * self.factor, self.max_gap_s)
        self.log(text)
        self.lines += 1
        self.since = 0
        self._last_s = now_s
        return True

    def clear(self) -> None:
        """The condition ended: its next occurrence logs at once (the counts go on)."""
        self._last_s = None
        self._gap_s = self.first_gap_s
