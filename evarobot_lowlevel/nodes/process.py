"""A node process: its executor, SIGINT and SIGTERM as a stop request, and the main() every node runs."""

from __future__ import annotations

from evarobot_lowlevel.errors import EvarobotError, ParameterError
from evarobot_lowlevel.interrupts import exit_after, quiet_exit


STOP_WATCHDOG_S = 1.2  # a node without data ends at the latest this long after a stop request
HARD_EXIT_GRACE_S = 0.7  # ... or this much later, from C, if its teardown hangs holding the GIL
EXECUTOR_ENV = 'EVAROBOT_EXECUTOR'  # events (default, as `evarobot run`) | single: the executor of a node process


def make_executor(kind: str | None = None, context=None):
    """EventsExecutor ('events'; default, or $EVAROBOT_EXECUTOR) or SingleThreadedExecutor ('single')."""
    import os

    kind = kind or os.environ.get(EXECUTOR_ENV, 'events')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if kind != 'single':
        raise ParameterError(f'{EXECUTOR_ENV}={kind!r}: expected events or single')
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


class Shutdown:
    """SIGINT and SIGTERM as a request that the program checks between two spins.

    Raising KeyboardInterrupt from the handler would land anywhere, also inside rclpy (half-built Tasks
    print "Exception ignored in Future.__del__" at exit), and rclpy's own handlers shut the context down
    under a callback that may be publishing (RCLError "context is invalid"). Instead the handler sets
    `requested`, and `check()` raises KeyboardInterrupt between two spins. A spin that waits for a future
    (spin_until_future_complete, which the EventsExecutor does not leave at its timeout while events keep
    coming) is ended by `watch(node, future)`: a 10 Hz steady timer that completes the future once a
    signal came. While `deferred` (building the nodes: a KeyboardInterrupt inside numba's compiler or
    rclpy would leave half-built objects whose finalizers print at exit), a first signal only sets the
    request and a second one ends the process at once (exit 130). With `exit_while_deferred` (a build
    that owns no data: a cold start compiles the kernels for a minute or more) the first signal already
    ends the process at once, quietly, exit 0. `ignore()` during the final cleanup: a second Ctrl-C must
    not cut a bag short. With `exit_after_s` (a running node that owns no data) a request also arms a
    watchdog: if the program has not ended that many seconds later (a rare hang in rclpy's or the DDS
    layer's teardown), it ends quietly with exit 0; if that hang holds the GIL, so that no Python code
    runs again, a C-level timer (`interrupts.exit_after`) ends it HARD_EXIT_GRACE_S later, exit 0 too.
    """

    def __init__(self, deferred: bool = False, *, exit_while_deferred: bool = False,
                 exit_after_s: float | None = None) -> None:
        """Install the handlers for SIGINT and SIGTERM (also when SIGINT was ignored: background jobs)."""
        import signal

        self.requested = False
        self.deferred = deferred
        self.exit_while_deferred = exit_while_deferred
        self.exit_after_s = exit_after_s
        self.timer = None
        self._watchdog = None
        self._previous = {sig: signal.signal(sig, self._handler) for sig in (signal.SIGINT, signal.SIGTERM)}

    def _handler(self, signum, frame) -> None:  # noqa: ARG002 - signal handler signature
        if self.deferred and (self.requested or self.exit_while_deferred):
            # A second signal while starting, or a start with nothing to lose: do not wait for it to finish.
            quiet_exit(130 if self.requested else 0)
        self.requested = True
        if self.exit_after_s is not None and self._watchdog is None and not self.deferred:
            import threading

            self._watchdog = threading.Timer(self.exit_after_s, quiet_exit, args=(0,))
            self._watchdog.daemon = True
            self._watchdog.start()
            # rclpy's destroy_node can hang in the DDS layer holding the GIL (measured: 1 process in
            # about 150 shutdowns); then the timer above never runs, this C-level deadline still does.
            exit_after(self.exit_after_s + HARD_EXIT_GRACE_S, 0)

    def watch(self, node, future) -> None:
        """Complete `future` (result None) within 0.1 s of a signal, from a timer of `node`."""
        from rclpy.clock import Clock, ClockType

        def poke() -> None:
            if self.requested and not future.done():
                future.set_result(None)

        self.timer = node.create_timer(0.1, poke, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def check(self) -> None:
        """Raise KeyboardInterrupt if a signal came."""
        if self.requested:
            raise KeyboardInterrupt

    def ignore(self) -> None:
        """Ignore SIGINT and SIGTERM from now on (cleanup)."""
        import signal

        for sig in self._previous:
            signal.signal(sig, signal.SIG_IGN)

    def restore(self) -> None:
        """Put back the handlers found at construction."""
        import signal

        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def run_node(node_cls, args: list[str] | None = None, *, build_owns_data: bool = False) -> None:
    """main() of every node: init, spin (executor of $EVAROBOT_EXECUTOR), clean shutdown on Ctrl-C/SIGTERM.

    A signal while the node is being built (a fresh install compiles the kernels there, for a minute or
    more) ends the process at once with exit 0: nothing has run yet. A node whose build opens its data
    (`build_owns_data`: the recorder's bag) instead sees the signal once built (a second one ends it at
    once). Once running, a signal is a request (`Shutdown`) seen within one spin: the node is closed (the
    recorder's bag) and destroyed while its context is still valid, with further signals ignored. Exit
    code 0, no traceback. A node without data that has not ended STOP_WATCHDOG_S after the signal ends
    then, quietly, exit 0.
    A node that sets `exit_requested` (the plant with at_end: exit) ends as after a signal, exit 0.
    An EvarobotError (a bad parameter) prints one line and exits 2.
    """
    import os

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = Shutdown(deferred=True, exit_while_deferred=not build_owns_data,
                    exit_after_s=None if build_owns_data else STOP_WATCHDOG_S)
    node = executor = None
    code = 0
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = node_cls()
        executor = make_executor()
        executor.add_node(node)
        if os.environ.get(EXECUTOR_ENV) == 'single':  # a slow setting chosen: said once
            node.get_logger().info(f'{EXECUTOR_ENV}=single: the SingleThreadedExecutor is slower than the default '
                                   'EventsExecutor (bench/bench_executables.py)')
        stop.deferred = False
        stop.check()  # a signal that came while the node was being built
        # Not executor.spin(): the EventsExecutor's spin() of rclpy Kilted busy-loops; spin_once returns
        # after each callback, or after 0.2 s without one.
        while not stop.requested and not getattr(node, 'exit_requested', False):  # a plant's at_end: exit
            executor.spin_once(timeout_sec=0.2)
    except KeyboardInterrupt:
        pass
    except EvarobotError as err:
        print(f'{node_cls.__name__}: error: {err}', flush=True)
        code = 2
    finally:
        stop.ignore()
        if executor is not None:
            # While the context is valid: left to Executor.__del__, its guard condition's destroy could
            # come after the context's shutdown and print "Exception ignored ... InvalidHandle" at exit.
            executor.shutdown(timeout_sec=0)
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        raise SystemExit(code)
