"""`evarobot sim --bag` in pieces: simulate 0.25 s of plant time, write what it completes, close the chunk.

A SIGKILL then loses only the piece being computed and the one not yet written (at most 0.5 s of plant
time with the default settings), and `evarobot recover` turns the BAG.partial-<pid> folder into a bag.
The finished bag holds message for message what `write_sim_bag(simulate(scenario))` writes: every
message is encoded by the same vectorised encoder (sim.output.fast), window by window of bag time, and
written in the same (time, topic) order.

The simulation runs ahead of the writing by `lead` steps: a window is written once every message in it
is computed, i.e. the joint_states whose jittered stamps fall in it and the estimate row nearest each
/diagnostics time in it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import math
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np

from evarobot_lowlevel.sim.output import common as sim_common, fast as sim_fast
from evarobot_lowlevel.bag.chunked import ChunkedBagWriter, contract_topics
from evarobot_lowlevel.bag.metadata import scenario_custom_data
from evarobot_lowlevel.bag.writer import _no_interrupts, check_new_bag_path, move_into_place, partial_dir, time_order
from evarobot_lowlevel.errors import BagError, DiskFullError
from evarobot_lowlevel.estimation.extract import Physical
from evarobot_lowlevel.sim import kernel as sk
from evarobot_lowlevel.sim.log import EstimateLog, SimLog
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import EXTRA_FIELDS, Stepper, extract_snapshots

PIECE_S = 0.25  # plant time per piece; the MCAP chunks close at the same plant-time span
_EST_FIELDS = tuple(field.name for field in dataclasses.fields(Physical))


class _Estimates:
    """An EstimateLog of the whole run, its rows filled as the snapshots are computed."""

    def __init__(self, run: Stepper) -> None:
        sc = run.scenario
        n = len(run.est_log)
        period = sc.sim.control_period_s
        self.run = run
        self.log = EstimateLog(sc.estimator.mode, np.arange(n) * run.prep.est_every * period,
                               *(np.zeros(n) for _ in range(len(_EST_FIELDS) + len(EXTRA_FIELDS))))
        self.done = 0
        self._last = None

    def fill(self) -> None:
        """Extract the snapshots computed since the last call."""
        upto = self.run.est_done
        if upto <= self.done:
            return
        sc = self.run.scenario
        phys, extra = extract_snapshots(sc.estimator, sc.estimator_model(), self.run.est_log[self.done:upto],
                                        self._last)
        rows = slice(self.done, upto)
        for name in _EST_FIELDS:
            getattr(self.log, name)[rows] = getattr(phys, name)
        for name in EXTRA_FIELDS:
            getattr(self.log, name)[rows] = extra[name]
        self._last = phys
        self.done = upto


def _live_log(run: Stepper, est: EstimateLog) -> SimLog:
    """A SimLog over the run's arrays (views: filled as the run advances)."""
    sl = run.step_log
    period = run.scenario.sim.control_period_s
    col = lambda c, n: sl[:, c : c + n]  # noqa: E731
    return SimLog(
        period_s=period, time_s=np.arange(len(sl)) * period, joint_pos_rad=col(sk.L_POS, 2),
        joint_vel_rad_s=col(sk.L_VEL, 2), joint_effort_nm=col(sk.L_EFF, 2), voltage_v=col(sk.L_VOLT, 2),
        cmd_vel=col(sk.L_CMD, 2), ref_pose=col(sk.L_REF, 3), true_state=col(sk.L_TRUE, 5), odom=col(sk.L_ODOM, 5),
        estimates=est, true_inertia=run.prep.truth, scenario={'joint_states.effort': run.scenario.joint_states.effort,
                  'controller.feedforward': run.scenario.controller.feedforward,
                  **{k: v for k, v in run.scenario.to_flat().items() if k.startswith(('robot.', 'payload.', 'encoder.', 'plant.', 'sim.'))}},
        joint_states=run.js_log, excitation_gate=sl[:, sk.L_GATE],
    )


def _in(t_ns: np.ndarray, lo: int, hi: int) -> slice:
    """Index range of the sorted times in [lo, hi)."""
    return slice(int(np.searchsorted(t_ns, lo, 'left')), int(np.searchsorted(t_ns, hi, 'left')))


def window_series(log: SimLog, tm: sim_common.Times, lo_ns: int, hi_ns: int, js_done: int) -> sim_fast.Series:
    """Every contract message with a bag time in [lo_ns, hi_ns), encoded as `sim_fast.encode` encodes it."""
    steps = _in(tm.step_ns, lo_ns, hi_ns)
    k0 = steps.start
    slow = tm.slow_rows[(tm.slow_rows >= steps.start) & (tm.slow_rows < steps.stop)]
    ests = _in(tm.estimate_ns, lo_ns, hi_ns)
    diags = _in(tm.diag_ns, lo_ns, hi_ns)
    truth = [e for e, t in zip(log.true_inertia, tm.inertia_ns) if lo_ns <= t < hi_ns]
    js = log.joint_states[:js_done] if log.joint_states is not None else None
    if js is not None:
        _, bag_ns = sim_fast.joint_states_stamps(js)
        js = js[(bag_ns >= lo_ns) & (bag_ns < hi_ns)]
    est = log.estimates
    est_w = dataclasses.replace(est, **{f.name: getattr(est, f.name)[ests] for f in dataclasses.fields(est)
                                        if f.name != 'mode'})
    step_cols = ('time_s', 'joint_pos_rad', 'joint_vel_rad_s', 'joint_effort_nm', 'voltage_v', 'cmd_vel', 'ref_pose',
                 'true_state', 'odom')
    part = dataclasses.replace(log, estimates=est_w, true_inertia=truth, joint_states=js,
                               **{name: getattr(log, name)[steps] for name in step_cols})
    empty = np.zeros(0, np.int64)
    part_tm = sim_common.Times(step_ns=tm.step_ns[steps], slow_rows=slow - k0, estimate_ns=tm.estimate_ns[ests],
                               inertia_ns=tm.inertia_ns[(tm.inertia_ns >= lo_ns) & (tm.inertia_ns < hi_ns)],
                               diag_ns=empty, diag_rows=np.zeros(0, np.intp))
    out = sim_fast.encode(part, part_tm)
    out['/diagnostics'] = (tm.diag_ns[diags], sim_common.estimate_diagnostics(est, tm.diag_ns[diags],
                                                                             tm.diag_rows[diags],
                                                                             sim_common.feedforward_of(log)))
    return out


def lead_steps(run: Stepper, piece_steps: int) -> int:
    """How far the simulation must be ahead of the window being written (steps)."""
    prep = run.prep
    h = run.scenario.sim.control_period_s
    jitter = float(np.max(np.abs(prep.jitter))) if len(prep.jitter) else 0.0
    return max(piece_steps, int(math.ceil((jitter + prep.est_every * h) / h)) + 2)


def write_sim_bag_streaming(path: str | os.PathLike[str], scenario: Scenario, storage: str = 'mcap',
                            progress: Callable[[float], None] | None = None, piece_s: float = PIECE_S,
                            max_duration_s: float = 0.0, max_size_bytes: int = 0) -> SimLog:
    """Simulate `scenario` and write its bag at `path` piece by piece; returns the run's SimLog.

    The bag is written in `path.partial-<pid>/<name>/` and renamed into place when complete (as
    `write_sim_bag`). `progress(t_s)` is called after each piece with the plant time simulated so far.
    max_duration_s, max_size_bytes: split into several storage files (ChunkedBagWriter); 0: one file.
    """
    path = Path(path)
    check_new_bag_path(path)
    run = Stepper(scenario)
    est = _Estimates(run)
    log = _live_log(run, est.log)
    tm = sim_common.times(log)
    period = scenario.sim.control_period_s
    piece = max(1, int(round(piece_s / period)))
    lead = lead_steps(run, piece)
    step_ns = int(round(period * 1e9))
    piece_ns = piece * step_ns
    names = list(window_series(log, tm, 0, 0, 0))  # the topics sim_fast.encode writes, in its order
    end_ns = int(tm.step_ns[-1])
    tmp = partial_dir(path)
    inner = tmp / path.name
    writer = ChunkedBagWriter(inner, storage, contract_topics(names), chunk_s=piece_s, max_duration_s=max_duration_s,
                              max_size_bytes=max_size_bytes, custom_data=scenario_custom_data(scenario))
    run.advance(piece)  # the first piece (and the kernels' loading) before anything is on disk
    first = True
    enabled = gc.isenabled()
    gc.disable()  # no cycles among the messages; collections during the write only cost time (as write_series)
    try:
        tmp.mkdir()
        writer.open()
        lo, w = -2**62, 0  # window w: bag times [lo, (w + 1) piece); the first and the last are open-ended
        while True:
            if not first:
                run.advance(run.k_done + piece)
            first = False
            est.fill()
            if progress is not None:
                progress((run.k_done - 1) * period)
            ready = 2**62 if run.finished else (run.k_done - lead) * step_ns  # every message before is computed
            while True:
                hi = (w + 1) * piece_ns
                last = hi > end_ns
                if last:
                    hi = 2**62
                if hi > ready:
                    break
                _write(writer, window_series(log, tm, lo, hi, run.js_done))
                writer.flush()
                lo, w = hi, w + 1
                if last:
                    break
            if run.finished:
                break
        writer.close()
        move_into_place(inner, path, tmp)
    except DiskFullError:  # the pieces written so far are kept where they are: `evarobot recover PATH`
        raise DiskFullError(f'{path}: disk full after {writer.message_count} messages: stopped; the bag '
                            f'written so far is kept in {tmp} (`evarobot recover {path}` makes it {path}, '
                            'once there is room)') from None
    except OSError as err:
        with contextlib.suppress(BagError):
            writer.close()
        shutil.rmtree(tmp, ignore_errors=True)
        raise BagError(f'{path}: cannot write bag: {err.strerror or err}') from None
    except BaseException:
        with _no_interrupts():
            writer.close()
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        if enabled:
            gc.enable()
    return run.log()


def _write(writer: ChunkedBagWriter, series: sim_fast.Series) -> None:
    """Write one window's messages in (time, topic) order."""
    order, parts, t_list, c_list, r_list = time_order(series)
    writer.write_batch(order, t_list, c_list, parts, r_list)
