"""Input of a node that may fall behind its writers: every sample kept, every loss counted and said.

The estimator is not part of the lockstep loop (the plant waits for the controller only), so on a loaded
machine it can fall seconds behind joint_states. A KEEP_LAST reader then overwrites the oldest samples it
has received and not yet taken, and DDS reports nothing: with its process starved of CPU (one core, nice
10, beside a busy loop) the estimator lost a third of 13 s of joint_states that way, without a word.
`BEHIND_QOS` keeps every sample received instead; what is lost is then what the writer's own history
(`common.STEP_DEPTH` samples) dropped before delivery, which DDS reports as message_lost events.
`LostInput` counts those per topic and logs them (the estimator's and the recorder's subscriptions).
`InputSilence` says when one topic stops while another still comes, which DDS does not report at all.
"""

from __future__ import annotations

import time

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LOG_EVERY_S = 1.0  # at most one log line per topic this often

BEHIND_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


class LostInput:
    """Messages DDS reports lost on each subscribed topic (message_lost events), logged as they come."""

    def __init__(self, node: Node) -> None:
        """No topic yet."""
        self.node = node
        self.counts: dict[str, int] = {}

    def events(self, topic: str) -> SubscriptionEventCallbacks:
        """Event callbacks for the subscription of `topic` (as named in the counts)."""
        self.counts[topic] = 0

        logged = [-LOG_EVERY_S]  # steady time of this topic's last line

        def on_lost(info) -> None:
            if info.total_count_change <= 0:  # Fast DDS repeats the event with no change
                return
            self.counts[topic] += int(info.total_count_change)
            now = time.monotonic()
            if now - logged[0] >= LOG_EVERY_S:
                logged[0] = now
                self.node.get_logger().error(f'{topic}: {info.total_count_change} messages lost before they '
                                             f'reached {self.node.get_name()} ({self.counts[topic]} so far): it '
                                             'fell behind')

        return SubscriptionEventCallbacks(message_lost=on_lost)

    @property
    def total(self) -> int:
        """Messages lost on every topic."""
        return sum(self.counts.values())

    def warning(self) -> str | None:
        """One line naming the topics with losses, None without any."""
        lost = [f'{t} {n}' for t, n in self.counts.items() if n]
        return f'messages lost (the node fell behind): {", ".join(lost)}' if lost else None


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
