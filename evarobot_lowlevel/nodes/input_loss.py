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
    """Messages missing from a regular stream by its stamps: a gap of k periods is k - 1 missing.

    The period is the median of the first LEARN positive intervals (the stream's own rate, which the
    recorder is not told); intervals under 1.5 periods count nothing, so stamp jitter of up to about a
    quarter of a period is not counted as loss.
    """

    LEARN = 20

    def __init__(self) -> None:
        """No sample yet."""
        self.last_ns: int | None = None
        self.period_ns = 0
        self.seen = 0
        self.early: list[int] = []  # gaps of the first samples, counted once the period is known

    def missing(self, t_ns: int) -> int:
        """Messages missing between the previous sample and this one stamped `t_ns`."""
        last, self.last_ns = self.last_ns, t_ns
        if last is None or t_ns <= last:
            if last is not None and t_ns <= last:
                self.last_ns = last  # an older or repeated stamp: not a gap
            return 0
        dt = t_ns - last
        if self.seen < self.LEARN:
            self.seen += 1
            self.early.append(dt)
            if self.seen < self.LEARN:
                return 0
            gaps, self.early = self.early, []
            self.period_ns = sorted(gaps)[len(gaps) // 2]
            return sum(self._gap(g) for g in gaps)
        return self._gap(dt)

    def _gap(self, dt_ns: int) -> int:
        if dt_ns < 1.5 * self.period_ns:
            return 0
        return int(dt_ns / self.period_ns + 0.5) - 1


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
