"""Input of a node that may fall behind its writers: every sample kept, every loss counted and said.

The estimator is not part of the lockstep loop (the plant waits for the controller only), so on a loaded
machine it can fall seconds behind joint_states. A KEEP_LAST reader then overwrites the oldest samples it
has received and not yet taken, and DDS reports nothing: with its process starved of CPU (one core, nice
10, beside a busy loop) the estimator lost a third of 13 s of joint_states that way, without a word.
`BEHIND_QOS` keeps every sample received instead; what is lost is then what the writer's own history
(`common.STEP_DEPTH` samples) dropped before delivery.

`LostInput` counts those losses per topic from the samples themselves, never from DDS's sample-lost
(message_lost) event: Fast DDS's handling of that event has a lock-order inversion (the executor's thread
holds the event's mutex and waits for the reader's lock, while a shared-memory transport thread holds
that lock and waits for the mutex), which deadlocked a realtime run with an outside node subscribed to the
every-step topics (1 run in 4), SIGINT included. A subscription without event callbacks never enters
that path. The counts come from stamps: the estimator's joint_states missing by their stamps at
joint_states.rate_hz, the recorder's gaps in the stamps of the regular every-step topics (`StampGaps`).
`InputSilence` says when one topic stops while another still comes, which DDS does not report at all.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LOG_EVERY_S = 1.0  # at most one log line per topic this often

BEHIND_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


class LostInput:
    """Messages lost on each subscribed topic, counted by the node from stamps and logged once a second."""

    def __init__(self, node: Node) -> None:
        """No topic yet; a steady 1 s timer logs new losses."""
        self.node = node
        self._added: dict[str, int] = {}
        self._sources: dict[str, Callable[[], int]] = {}
        self._logged: dict[str, int] = {}
        self.timer = node.create_timer(LOG_EVERY_S, self.say, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def events(self, topic: str) -> None:
        """Register `topic` (as named in the counts). Returns no event callbacks: see the module docstring."""
        self._added.setdefault(topic, 0)
        self._logged.setdefault(topic, 0)

    def count_from(self, topic: str, source: Callable[[], int]) -> None:
        """The losses of `topic` are what `source()` says (a node's own count, e.g. by stamps)."""
        self.events(topic)
        self._sources[topic] = source

    def add(self, topic: str, n: int) -> None:
        """`n` more messages of `topic` lost."""
        self._added[topic] = self._added.get(topic, 0) + n

    @property
    def counts(self) -> dict[str, int]:
        """Messages lost per topic so far."""
        return {t: self._sources[t]() if t in self._sources else n for t, n in self._added.items()}

    def say(self) -> None:
        """Log one line per topic whose count rose since the last call."""
        for topic, n in self.counts.items():
            new = n - self._logged.get(topic, 0)
            if new > 0:
                self._logged[topic] = n
                self.node.get_logger().error(f'{topic}: {new} messages lost before they reached '
                                             f'{self.node.get_name()} ({n} so far): it fell behind')

    @property
    def total(self) -> int:
        """Messages lost on every topic."""
        return sum(self.counts.values())

    def warning(self) -> str | None:
        """One line naming the topics with losses, None without any."""
        lost = [f'{t} {n}' for t, n in self.counts.items() if n]
        return f'messages lost (the node fell behind): {", ".join(lost)}' if lost else None


class StampGaps:
    """Messages missing from a regular stream by its stamps, counted once the stream has gone past them.

    The grid's period and phase are fitted to the first LEARN + 1 stamps (the stream's own rate, which the
    recorder is not told). After that each stamp is put on the stream's grid of periods (a slot, counted
    from the highest slot filled), and a slot counts as missing only once a sample WINDOW slots later has
    come and the slot is still empty. Samples that arrive out of order, or a second publisher's on the
    same topic (a forger's, stamped between the stream's, or a node echoing its own stamps a few periods
    ahead), are off the grid (ignored), fill slots or repeat them: they never read as loss. A real hole is
    counted WINDOW periods late, the rest at `flush()`. A sample more than WINDOW slots ahead is set
    aside: the stream jumped (the reader fell behind and the writer's history dropped samples) once
    FAR_CONFIRM such samples come and none on the grid; otherwise it is a stranger's and ignored. Stamp
    jitter of up to a fifth of a period is not counted as loss (exact in 200 of 200 streams with ten
    holes and uniform jitter): the grid follows the stamps' phase and period (gains GRID_GAIN, PERIOD_GAIN).
    While the topic has a second publisher the count is paused (`pause()`, `resume()`): a stranger stamping
    on the grid far ahead of the stream would read as a jump.
    """

    LEARN = 20
    WINDOW = 200  # slots
    FAR_CONFIRM = 20  # samples beyond the window, and none on it, that make a jump
    GRID_GAIN = 0.1
    PERIOD_GAIN = 0.005
    OFF_GRID = 0.35  # periods: a stamp this far from every slot is not the stream's

    def __init__(self) -> None:
        """No sample yet."""
        self.last_ns: int | None = None
        self.period_ns = 0.0
        self.seen = 0
        self.early: list[int] = []  # intervals of the first samples, counted once the period is known
        self.slot = 0  # every slot up to this one is filled or counted missing
        self.ahead: set[int] = set()  # filled slots beyond `slot`
        self.top = 0  # the highest slot filled
        self.top_ns = 0.0  # the stamp the grid gives that slot
        self.far: list[int] = []  # stamps beyond the window since the last sample on it
        self.paused = False
        self.holes: list[tuple[str, float, int]] = []  # (how, stamp of the first missing, count), to be said

    def take_holes(self) -> list[tuple[str, float, int]]:
        """The holes counted since the last call: (how it was found, first missing stamp ns, count)."""
        holes, self.holes = self.holes, []
        return holes

    def pause(self) -> None:
        """Count nothing until `resume()`; the holes not yet counted are forgotten."""
        self.__init__()
        self.paused = True

    def resume(self) -> None:
        """Count again from the next sample, on a grid fitted afresh."""
        self.__init__()

    def missing(self, t_ns: int) -> int:
        """Messages now known missing, after the sample stamped `t_ns` (0 while paused)."""
        if self.paused:
            return 0
        if self.seen < self.LEARN:
            return self._learn(t_ns)
        slots = (t_ns - self.top_ns) / self.period_ns
        k = round(slots)
        n = self.top + k
        if n <= self.slot or n in self.ahead or abs(slots - k) > self.OFF_GRID:
            return 0  # an older or repeated slot, or a stamp off the grid (a stranger's)
        if k > self.WINDOW:
            return self._beyond(t_ns)
        self.far.clear()
        if k > 0:
            predicted = self.top_ns + k * self.period_ns
            error = t_ns - predicted  # an alpha-beta tracker of the stream's phase and period
            self.top_ns = predicted + self.GRID_GAIN * error
            self.period_ns += self.PERIOD_GAIN * error / k
            self.top = n
        self.ahead.add(n)
        self._advance()
        lost = 0
        while self.top - self.slot > self.WINDOW:
            lost += self._skip_hole()
        return lost

    def flush(self) -> int:
        """Messages missing below the highest slot filled (at the end of the stream)."""
        lost = 0
        while self.ahead:
            lost += self._skip_hole()
        return lost

    def _learn(self, t_ns: int) -> int:
        last, self.last_ns = self.last_ns, t_ns
        if last is None or t_ns <= last:
            if last is not None:
                self.last_ns = last  # an older or repeated stamp: not a gap
            return 0
        self.seen += 1
        self.early.append(t_ns - last)
        if self.seen < self.LEARN:
            return 0
        gaps, self.early = self.early, []
        median = sorted(gaps)[len(gaps) // 2]
        steps = [max(1, int(g / median + 0.5)) for g in gaps]
        slots = np.concatenate(([0], np.cumsum(steps)))
        stamps = t_ns - np.concatenate(([0], np.cumsum(gaps[::-1])))[::-1]
        self.period_ns, start_ns = np.polyfit(slots, stamps - stamps[0], 1)  # the grid by least squares
        self.top = int(slots[-1])
        self.slot = self.top
        self.top_ns = float(stamps[0] + start_ns + self.period_ns * slots[-1])
        lost = int(slots[-1]) - len(gaps)
        if lost:
            self.holes.append(('while the grid was fitted', float(stamps[0]), lost))
        return lost

    def _advance(self) -> None:
        """Move `slot` over the filled slots that follow it."""
        while self.slot + 1 in self.ahead:
            self.slot += 1
            self.ahead.remove(self.slot)

    def _skip_hole(self) -> int:
        """Count the empty slots before the next filled one as lost, and move past them."""
        first = min(self.ahead)
        self.ahead.remove(first)
        lost, self.slot = first - self.slot - 1, first
        if lost:
            self._hole('hole', self.slot - lost, lost)
        self._advance()
        return lost

    def _hole(self, how: str, first_slot: int, n: int) -> None:
        if len(self.holes) < 100:
            self.holes.append((how, self.top_ns + (first_slot - self.top) * self.period_ns, n))

    def _beyond(self, t_ns: int) -> int:
        self.far.append(t_ns)
        if len(self.far) < self.FAR_CONFIRM:
            return 0
        far, self.far = self.far, []
        lost = self.flush()
        n = self.top + round((far[0] - self.top_ns) / self.period_ns)
        lost += n - self.slot - 1
        self._hole('jump', self.slot + 1, n - self.slot - 1)
        self.slot, self.top, self.top_ns = n, n, float(far[0])
        return lost + sum(self.missing(t) for t in far[1:])


class PausedWhileCrowded:
    """Each topic's `StampGaps` paused while the topic has more than one publisher (watched every WATCH_S),
    and counting afresh once one publisher has been left for SETTLE_S; each pause is logged once."""

    WATCH_S = 0.1
    SETTLE_S = 0.5  # a crowded topic's last foreign samples arrive before its grid is fitted again

    def __init__(self, node: Node, gaps: dict[str, StampGaps]) -> None:
        """Watch the publishers of every topic in `gaps` (resolved names)."""
        self.node, self.gaps = node, gaps
        self.publishers = {topic: 0 for topic in gaps}
        self._one_since: dict[str, float | None] = {topic: None for topic in gaps}
        self.timer = node.create_timer(self.WATCH_S, self.watch, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def watch(self) -> None:
        """Pause or resume each topic's count by its publishers now."""
        now = time.monotonic()
        for topic, gaps in self.gaps.items():
            n = self.publishers[topic] = self.node.count_publishers(topic)
            if n > 1:
                self._one_since[topic] = None
                if not gaps.paused:
                    gaps.pause()
                    self.node.get_logger().warning(f'{topic}: {n} publishers: its losses are not counted '
                                                   'until one is left')
            elif gaps.paused:
                since = self._one_since[topic]
                if since is None:
                    self._one_since[topic] = now
                elif now - since >= self.SETTLE_S:
                    gaps.resume()
                    self._one_since[topic] = None
                    self.node.get_logger().info(f'{topic}: one publisher again: its losses are counted')

    def paused(self) -> dict[str, int]:
        """Topic -> publishers now, for each topic whose count is paused."""
        return {topic: self.publishers[topic] for topic, gaps in self.gaps.items() if gaps.paused}


class InputSilence:
    """A topic that stopped coming while another one kept coming: the node's input is cut off (its writer
    gone, or a transport that dropped this reader), which DDS does not report. One logged error per silence.

    The other topic must have come over a span of after_s / 2 since the last message of the watched one, so
    a stalled node's backlog, which brings many messages of one topic at once, is not a silence.
    """

    def __init__(self, node: Node, topic: str, beside: str, after_s: float) -> None:
        """Watch `topic` against `beside`; silent after `after_s` of wall time without it."""
        self.node, self.topic, self.beside, self.after_s = node, topic, beside, after_s
        self.last_s: float | None = None  # the watched topic's latest message
        self.beside_s: tuple[float, float] | None = None  # the first and the latest other message since
        self.silences = 0  # silences said so far
        self._said = False

    def heard(self, topic: str) -> float:
        """A message of `topic` came now; returns now (monotonic seconds)."""
        now = time.monotonic()
        if topic == self.topic:
            self.last_s, self.beside_s, self._said = now, None, False
        elif self.last_s is not None:
            self.beside_s = (self.beside_s[0] if self.beside_s else now, now)
        return now

    def check(self) -> None:
        """Say a new silence (call about once a second)."""
        if self._said or self.last_s is None or self.beside_s is None:
            return
        now = time.monotonic()
        first_s, latest_s = self.beside_s
        if now - self.last_s >= self.after_s and latest_s - first_s >= 0.5 * self.after_s and now - latest_s < 1.0:
            self._said = True
            self.silences += 1
            self.node.get_logger().error(f'no {self.topic} for {now - self.last_s:.1f} s while {self.beside} still '
                                         f'comes: the input of {self.node.get_name()} is cut off')
