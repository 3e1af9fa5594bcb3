"""`evarobot run` refuses a DDS domain where another graph already has its nodes or drives its topics.

Two graphs on one domain fight: each controller sees two joint_states publishers and ignores both, and
each lockstep plant waits out its command timeout at every step, a run of hours instead of seconds.
"""

from __future__ import annotations

import collections
import os
import time

from evarobot_lowlevel.errors import EvarobotError

GRAPH_CHECK_S = 0.5  # wall time, once this run's graph is up, for the other participants' nodes to show
FOUND_MORE_S = 0.3  # after a first finding, wall time to collect the rest for the message


def other_graph(node, own_nodes: dict[tuple[str, str], int], sole_topics: dict[str, int]) -> list[str]:
    """What on the graph is not this run's: node names (name, namespace) seen more often than this run has
    them (`own_nodes`), and topics of `sole_topics` with more publishers than this run's."""
    seen = collections.Counter(node.get_node_names_and_namespaces())
    found = [f'{ns.rstrip("/")}/{name} (a node of that name)' for (name, ns), mine in own_nodes.items()
             if seen[(name, ns)] > mine]
    for topic, mine in sole_topics.items():
        more = node.count_publishers(topic) - mine
        if more > 0:
            found.append(f'{topic} ({more} more publisher{"s" if more > 1 else ""})')
    return found


def refuse_other_graph(executor, node, own_nodes: dict[tuple[str, str], int], sole_topics: dict[str, int], stop,
                       wait_s: float = GRAPH_CHECK_S) -> GraphWatch:
    """Spin `wait_s` while checking `other_graph`; raise EvarobotError naming what was found. Returns the
    watch to call during the run."""
    end = time.monotonic() + wait_s
    while True:
        found = other_graph(node, own_nodes, sole_topics)
        if found:  # a node's name comes with its participant's graph message, after its topics: wait for both
            more = time.monotonic() + FOUND_MORE_S
            while time.monotonic() < more:
                executor.spin_once(timeout_sec=0.02)
            found = other_graph(node, own_nodes, sole_topics) or found
            raise EvarobotError(_message(found))
        if time.monotonic() >= end:
            return GraphWatch(node, own_nodes, sole_topics)
        executor.spin_once(timeout_sec=0.02)
        stop.check()


def _message(found: list[str]) -> str:
    domain = os.environ.get('ROS_DOMAIN_ID', '0')
    return (f'another graph is on DDS domain {domain}: {", ".join(found)}; stop it, or set ROS_DOMAIN_ID to a '
            'free domain')


def own_names(robots: list[tuple[str, list[str]]], count: int = 1) -> dict[tuple[str, str], int]:
    """{(name, namespace): count} of each robot's (namespace, node names), as the graph lists them."""
    return {(name, '/' + ns.strip('/')): count for ns, names in robots for name in names}


def sole_topics(namespaces: list[str], count: int = 1) -> dict[str, int]:
    """The topics only this run publishes, `count` publishers each per robot (1 once its graph is up, 0
    before): joint_states, wheel_voltage_cmd."""
    prefixes = ['/' + ns.strip('/') if ns.strip('/') else '' for ns in namespaces]
    return {f'{p}/{topic}': count for p in prefixes for topic in ('joint_states', 'wheel_voltage_cmd')}


class GraphWatch:
    """`other_graph` once per `period_s` during a run: another graph that joins, or was discovered late,
    ends the run with the start's error instead of slowing it to its command timeouts."""

    def __init__(self, node, own_nodes: dict[tuple[str, str], int], sole_topics: dict[str, int],
                 period_s: float = 1.0) -> None:
        """Watch the graph of `node` for names and publishers beyond this run's."""
        self.node, self.own_nodes, self.sole_topics, self.period_s = node, own_nodes, sole_topics, period_s
        self.next_s = time.monotonic() + period_s

    def check(self) -> None:
        """Raise EvarobotError if another graph is found (at most one look per period)."""
        now = time.monotonic()
        if now < self.next_s:
            return
        self.next_s = now + self.period_s
        found = other_graph(self.node, self.own_nodes, self.sole_topics)
        if found:
            raise EvarobotError(_message(found))
