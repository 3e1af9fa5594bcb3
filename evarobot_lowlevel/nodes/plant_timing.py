"""The plant node's wall-clock side: realtime pacing, async step timing, late steps and command latency."""

from __future__ import annotations

import math
import time

import numpy as np

PACE_SLACK_NS = 2_000_000  # realtime: how far sim time may run ahead of the wall clock
RING = 4096  # async: publish times kept for the latency of late answers


class StepTiming:
    """Wall time of the plant's steps: when they are due, how late they came, how fast commands answer."""

    def __init__(self, period_ns: int, real_time_factor: float) -> None:
        """period_ns: one control period of plant time; real_time_factor: realtime mode's pace."""
        self.period_ns = period_ns
        self.pace_period_ns = period_ns / real_time_factor  # realtime: wall nanoseconds per step
        self.late_steps = 0
        self.max_lag_ns = 0
        self.latencies_ns: list[int] = []
        self.t0_mono_ns = 0  # async: monotonic time of step 0 (0 = not async)
        self.pace_t0_ns = 0  # realtime: monotonic time of step 0
        self.sent_mono_ns = [0] * RING  # async: when each recent step was published
        self.wall_start = math.nan
        self.wall_end = math.nan

    def start(self, free_running: bool) -> None:
        """Step 0 is now; `free_running` (async) also times the steps and command answers."""
        now = time.monotonic_ns()
        if free_running:
            self.t0_mono_ns = now
        self.pace_t0_ns = now
        self.wall_start = time.monotonic()

    def finish(self) -> None:
        """The run ended now."""
        self.wall_end = time.monotonic()

    def _lag(self, lag_ns: int, late_after_ns: float) -> None:
        if lag_ns > late_after_ns:
            self.late_steps += 1
        if lag_ns > self.max_lag_ns:
            self.max_lag_ns = lag_ns

    def pace(self, step_index: int) -> None:
        """Realtime: wait for step `step_index + 1`'s wall-clock time (absolute schedule: no drift).

        Sim time may run up to PACE_SLACK_NS ahead of the wall clock; beyond that the plant sleeps until
        the step is due. Sleeping every few steps rather than before each one matters on a loaded
        machine: each sleep gives the core away for a scheduler slice, which a per-step sleep would
        pay a thousand times a second. A step that comes more than one wall period after its time (the
        graph is slower than the factor) counts as late; the schedule is not shifted, so a graph that
        catches up regains the factor.
        """
        due = self.pace_t0_ns + int((step_index + 1) * self.pace_period_ns)
        now = time.monotonic_ns()
        if now < due:
            if due - now > PACE_SLACK_NS:
                time.sleep((due - now) * 1e-9)
            return
        self._lag(now - due, self.pace_period_ns)

    def due_step(self, now_ns: int) -> int:
        """Async: the step whose wall-clock time has come (half a period of timer phase tolerated)."""
        return (now_ns - self.t0_mono_ns + self.period_ns // 2) // self.period_ns

    def take_step(self, step_index: int, now_ns: int) -> None:
        """Async: step `step_index + 1` is taken at `now_ns`; more than a period after its time is late."""
        self._lag(now_ns - (self.t0_mono_ns + (step_index + 1) * self.period_ns), self.period_ns)

    def sent(self, step_index: int) -> None:
        """Async: the step was published now."""
        if self.t0_mono_ns:
            self.sent_mono_ns[step_index % RING] = time.monotonic_ns()

    def answered(self, step_index: int, stamp_ns: int, t0_ns: int) -> None:
        """Async: a command stamped `stamp_ns` (step stamp) arrived now, at plant step `step_index`."""
        k = (stamp_ns - t0_ns) // self.period_ns
        if 0 <= step_index - k < RING:  # latency from publishing step k to its answer
            self.latencies_ns.append(time.monotonic_ns() - self.sent_mono_ns[k % RING])

    def latency_stats(self) -> tuple[float, float]:
        """Command latency p50 and p99 in seconds (async; NaN without samples)."""
        if not self.latencies_ns:
            return math.nan, math.nan
        p50, p99 = np.percentile(np.asarray(self.latencies_ns[-100000:]) * 1e-9, [50, 99])
        return float(p50), float(p99)

    def achieved_rtf(self, plant_time_s: float, finished: bool) -> float:
        """Plant time over wall time since the start (to the end once finished); NaN before the start."""
        end = self.wall_end if finished else time.monotonic()
        wall = end - self.wall_start
        return plant_time_s / wall if wall > 0 else math.nan
