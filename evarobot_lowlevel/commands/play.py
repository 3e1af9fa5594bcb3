"""`evarobot play BAG [--rate R] [--start-offset S] [--loop] [--topics ...] [--clock HZ] [--remap a:=b]`.

Republishes a bag's messages (raw bytes, no deserialisation) on live ROS 2 topics with the QoS the bag
recorded, at `--rate` times bag speed, and publishes /clock from bag time at `--clock` Hz of wall time
(the recorded /clock is then not republished), so nodes with use_sim_time:=true run on bag time.
Reliable publishers wait (up to 10 s) until every subscriber acknowledged everything before exiting.
When the player falls behind (a stall) it shifts its schedule rather than publishing the backlog in a
burst, so subscribers keeping up with the recorded rate never see more than the recorded queue depth.
The only bag command that needs rclpy.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import time

from evarobot_lowlevel.commands.paths import nonempty

CATCH_UP_S = 0.002  # lateness made up by publishing faster; beyond it the schedule shifts


def _number(text: str, low: float, high: float, *, strict: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: not a number') from None
    if not math.isfinite(value) or value < low or (strict and value == low) or value > high:
        raise argparse.ArgumentTypeError(f'{text}: must be a finite number {">" if strict else ">="} {low:g} '
                                         f'and <= {high:g}')
    return value


def _bounded(low: float, high: float, *, strict: bool = False):
    """argparse type: a finite number in [low, high] (low excluded if strict)."""
    return lambda text: _number(text, low, high, strict=strict)


MIN_RATE = 0.01  # --rate: at most 100x slower than the bag (a slower replay is a hang, not a replay)
_positive = _bounded(MIN_RATE, 1000.0)  # --rate
_non_negative = _bounded(0.0, 1e6)  # seconds


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags as `ros2 bag play` spells them, plus two waits that make lossless replays reproducible."""
    parser.add_argument('bag', metavar='BAG', type=nonempty, help='rosbag2 folder (or .mcap / .db3 file)')
    parser.add_argument('--rate', type=_positive, default=1.0, metavar='R', help='playback speed factor (1)')
    parser.add_argument('--start-offset', type=_non_negative, default=0.0, metavar='S',
                        help='start S seconds after the bag start')
    parser.add_argument('--loop', action='store_true', help='play again from the start when done (Ctrl-C stops)')
    parser.add_argument('--topics', nargs='+', default=[], metavar='TOPIC', help='only these topics')
    parser.add_argument('--clock', type=_bounded(0.0, 10000.0), default=100.0, metavar='HZ',
                        help='publish /clock at HZ of wall time from bag time (default 100; 0: replay the '
                             "bag's own /clock, if selected, as a plain topic)")
    parser.add_argument('--remap', action='append', default=[], metavar='FROM:=TO', help='publish FROM as TO')
    parser.add_argument('--wait-for-subscribers', type=_non_negative, default=0.0, metavar='S',
                        help='before playing, wait up to S seconds until every topic has a subscriber')
    parser.add_argument('--delay', type=_non_negative, default=0.0, metavar='S', help='sleep S seconds before playing')
    parser.add_argument('--quiet', action='store_true', help='no summary line at the end')


def _message_class(msgtype: str) -> type | None:
    """The rclpy message class of 'pkg/msg/Name', or None if the package is not installed."""
    pkg, kind, name = msgtype.split('/')
    try:
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ImportError, AttributeError):
        return None


def _enum(cls, value: int):
    """cls(value), or the system default for values rclpy no longer has (MANUAL_BY_NODE)."""
    try:
        return cls(value)
    except ValueError:
        return cls.SYSTEM_DEFAULT


def _qos_profile(qos: object | None):
    """rclpy QoSProfile from a rosbags Qos (None: keep last 10, reliable, volatile)."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

    if qos is None:
        return QoSProfile(depth=10)
    profile = QoSProfile(
        history=_enum(HistoryPolicy, int(getattr(qos.history, "value", qos.history))), depth=max(1, int(qos.depth)),  # type: ignore[attr-defined]
        reliability=_enum(ReliabilityPolicy, int(getattr(qos.reliability, "value", qos.reliability))),  # type: ignore[attr-defined]
        durability=_enum(DurabilityPolicy, int(getattr(qos.durability, "value", qos.durability))),  # type: ignore[attr-defined]
        liveliness=_enum(LivelinessPolicy, int(getattr(qos.liveliness, "value", qos.liveliness))))  # type: ignore[attr-defined]
    for field in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        value = getattr(qos, field)
        if (value.sec, value.nsec) not in ((0, 0), (9223372036, 854775807), (2147483647, 4294967295)):
            setattr(profile, field, Duration(seconds=value.sec, nanoseconds=value.nsec))
    return profile


def run(args: argparse.Namespace) -> int:
    """Play until the end (or forever with --loop)."""
    from evarobot_lowlevel.replay.playback import CLOCK_TOPIC, Playback, parse_remaps
    from evarobot_lowlevel.errors import BagError

    playback = Playback(args.bag, args.topics, parse_remaps(args.remap), clock_hz=args.clock)
    span_s = (playback.end_ns - playback.start_ns) / 1e9
    if args.start_offset > span_s:
        raise BagError(f'--start-offset {args.start_offset:g}: past the end of the bag ({span_s:.3f} s)')
    classes = {}
    for topic in list(playback.topics):
        cls = _message_class(topic.msgtype)
        if cls is None and not args.topics:  # e.g. /tf without tf2_msgs (not among the PyPI ROS packages)
            print(f'note: not playing {topic.bag_name}: message type {topic.msgtype} is not installed',
                  file=sys.stderr)
            playback.topics.remove(topic)
            continue
        if cls is None:
            raise BagError(f'{args.bag}: cannot publish {topic.bag_name}: message type {topic.msgtype} '
                           'is not installed')
        classes[topic.bag_name] = cls

    import rclpy
    from rclpy.duration import Duration
    from rclpy.signals import SignalHandlerOptions
    from rosbags.interfaces import QosReliability
    from rosgraph_msgs.msg import Clock

    from evarobot_lowlevel.nodes.process import Shutdown
    from evarobot_lowlevel.nodes.qos import CLOCK_QOS

    # Ctrl-C and SIGTERM end the playback between two messages, with the context still valid: rclpy's own
    # handlers would shut it down under a publish() ("publisher's context is invalid").
    stop = Shutdown(deferred=True)  # checked once set up, while waiting, and before each message
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('evarobot_play', start_parameter_services=False)
    publishers = []
    for t in playback.topics:
        try:
            publishers.append(node.create_publisher(classes[t.bag_name], t.out_name, _qos_profile(t.qos)))
        except Exception as err:  # noqa: BLE001 - rclpy raises several kinds for a bad name
            node.destroy_node()
            rclpy.try_shutdown()
            what = '--remap target' if t.out_name != t.bag_name else 'topic'
            raise BagError(f'{what} {t.out_name!r}: not a valid ROS topic name ({type(err).__name__})') from None
    clock_pub = None
    if args.clock > 0:  # as rosbag2's ClockQoS: keep last 1, best effort
        clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS)
    counts = [0] * len(publishers)
    ticks = 0
    reliable = [t.qos is None or t.qos.reliability == QosReliability.RELIABLE for t in playback.topics]
    lag = 0.0  # total schedule shift, s
    try:
        deadline = time.monotonic() + args.wait_for_subscribers
        waiting = [p for p in publishers + ([clock_pub] if clock_pub else [])]
        while waiting and time.monotonic() < deadline:
            waiting = [p for p in waiting if p.get_subscription_count() == 0]
            time.sleep(0.01)
            stop.check()
        if args.wait_for_subscribers and waiting:
            print(f'evarobot play: no subscriber on {", ".join(p.topic_name for p in waiting)} after '
                  f'{args.wait_for_subscribers:g} s; playing anyway', file=sys.stderr)
        if args.delay:
            time.sleep(args.delay)
        stop.deferred = False
        stop.check()
        while True:
            wall0 = time.perf_counter()
            for event in playback.events(args.rate, args.start_offset):
                stop.check()
                wait = wall0 + event.wall_s - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                elif wait < -CATCH_UP_S:  # late (a stall): shift the schedule instead of bursting, since a
                    wall0 -= wait  # burst overruns the recorded queue depths and subscribers lose messages
                    lag -= wait
                if event.topic < 0:
                    clock_pub.publish(event.data)  # type: ignore[union-attr]
                    ticks += 1
                else:
                    publishers[event.topic].publish(event.data)
                    counts[event.topic] += 1
            if not args.loop:
                break
        for pub, rel in zip(publishers, reliable):
            if rel:  # let every subscriber catch up before the publisher goes away
                pub.wait_for_all_acked(Duration(seconds=10))
    except KeyboardInterrupt:
        pass
    finally:
        stop.ignore()  # a second signal must not cut the shutdown short
        node.destroy_node()
        rclpy.try_shutdown()
        stop.restore()
    if not args.quiet:
        played = ', '.join(f'{t.out_name} {n}' for t, n in zip(playback.topics, counts))
        print(f'played {played}' + (f'; /clock {ticks} ticks' if args.clock > 0 else '') +
              f'; {1e3 * lag:.1f} ms behind schedule in all')
    return 0
