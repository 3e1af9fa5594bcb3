"""`evarobot sim --bag` in pieces: a resumable kernel, bit for bit one call, and a bag that a SIGKILL cannot empty."""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from conftest import PYTHON, ROOT
from evarobot_lowlevel.bag.recover import recover
from evarobot_lowlevel.sim.output.stream import write_sim_bag_streaming
from evarobot_lowlevel.sim.output.write import write_sim_bag
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import Stepper, simulate

CASES = {
    'default': {},
    'payload changes': {'payload.changes': '0.7:6,1.9:2'},
    'jitter': {'joint_states.stamp_jitter_s': 2e-4, 'disturbance.seed': 3},
    'slow joint_states without effort': {'joint_states.rate_hz': 130.0, 'joint_states.effort': False},
    'adaptive feedforward, paper': {'controller.feedforward': 'adaptive', 'estimator.mode': 'paper',
                                    'payload.mass_kg': 4.0},
    'adaptive feedforward, robust, change': {'controller.feedforward': 'adaptive', 'payload.changes': '1.2:8'},
}


def _scenario(overrides: dict[str, object], duration_s: float = 3.0) -> Scenario:
    return Scenario().with_overrides({'sim.duration_s': duration_s, **overrides})


@pytest.mark.parametrize('name', list(CASES))
def test_pieces_are_bit_for_bit_one_call(name: str) -> None:
    sc = _scenario(CASES[name])
    whole = simulate(sc)
    run = Stepper(sc)
    k = 0
    for size in (1, 1, 7, 250, 333, 3, 999, 1):  # odd sizes: pieces end anywhere (mid joint_states period)
        k += size
        run.advance(k)
        assert run.k_done == min(k, run.steps + 1)
    run.advance(run.steps + 1)
    pieces = run.log()
    for field in dataclasses.fields(whole):
        a, b = getattr(whole, field.name), getattr(pieces, field.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), field.name
    for field in dataclasses.fields(whole.estimates):
        a, b = getattr(whole.estimates, field.name), getattr(pieces.estimates, field.name)
        assert (np.array_equal(a, b, equal_nan=True) if isinstance(a, np.ndarray) else a == b), field.name
    assert whole.scenario['summary_raw'] == pieces.scenario['summary_raw']
    assert np.array_equal(whole.joint_states, pieces.joint_states)


def test_stepper_refuses_the_log_of_an_unfinished_run() -> None:
    run = Stepper(_scenario({}, 0.5))
    run.advance(10)
    with pytest.raises(RuntimeError, match='not finished'):
        run.log()


def _messages(bag: Path) -> list[tuple[str, int, bytes]]:
    with AnyReader([bag]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


@pytest.mark.parametrize('name', ['default', 'payload changes', 'jitter', 'slow joint_states without effort'])
def test_streamed_bag_is_message_for_message_the_one_shot_bag(name: str, tmp_path: Path) -> None:
    sc = _scenario(CASES[name], 2.6)  # not a whole number of pieces: the last window is short
    seen: list[float] = []
    log = write_sim_bag_streaming(tmp_path / 'streamed', sc, progress=seen.append)
    write_sim_bag(tmp_path / 'one_shot', simulate(sc))
    streamed, one_shot = _messages(tmp_path / 'streamed'), _messages(tmp_path / 'one_shot')
    assert len(streamed) == len(one_shot) > 8_000
    assert streamed == one_shot
    assert seen == sorted(seen) and seen[-1] == pytest.approx(2.6) and len(seen) >= 10
    assert np.array_equal(log.true_state, simulate(sc).true_state)
    meta = (tmp_path / 'streamed' / 'metadata.yaml').read_text()
    assert f'message_count: {len(one_shot)}' in meta
    assert not list(tmp_path.glob('*.partial-*'))


def test_streamed_sqlite3_bag_matches_too(tmp_path: Path) -> None:
    sc = _scenario({'payload.changes': '0.5:3'}, 1.3)
    write_sim_bag_streaming(tmp_path / 'streamed', sc, storage='sqlite3')
    write_sim_bag(tmp_path / 'one_shot', simulate(sc), storage='sqlite3')
    assert _messages(tmp_path / 'streamed') == _messages(tmp_path / 'one_shot')


def test_sigkill_mid_write_loses_at_most_a_second(tmp_path: Path, cli_env: dict[str, str]) -> None:
    """A real `evarobot sim --bag --progress`, SIGKILLed after a progress line, then `recover`."""
    bag = tmp_path / 'run'
    proc = subprocess.Popen([PYTHON, '-m', 'evarobot_lowlevel', 'sim', '--duration', '60', '--progress',
                             '--bag', str(bag)], cwd=ROOT, env=cli_env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    simulated = 0.0
    deadline = time.monotonic() + 180
    try:
        assert proc.stderr is not None
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            if not line:
                break
            if line.startswith('progress: simulated '):
                simulated = float(line.split()[2])
                if simulated >= 4.0:  # well inside the run, with chunks on disk
                    proc.send_signal(signal.SIGKILL)
                    break
    finally:
        proc.kill()
        proc.wait()
    assert 4.0 <= simulated < 60.0, 'the run finished (or never started) before the kill'
    assert not bag.exists()
    lines = recover(bag).lines()
    assert bag.is_dir(), lines
    with AnyReader([bag]) as reader:
        js = [t for c, t, _ in reader.messages() if c.topic == '/joint_states']
        clock = [t for c, t, _ in reader.messages() if c.topic == '/clock']
    kept = clock[-1] / 1e9
    # progress is printed after a piece is computed and before it is written: the process may have
    # computed up to one more piece (0.25 s) after the line we read
    assert simulated - kept <= 1.0 + 0.25, (simulated, kept, lines)
    step = np.diff(np.asarray(clock))
    assert clock[0] == 0 and np.all(step == 1_000_000), 'the kept prefix has a gap'
    assert js[0] == 0 and np.all(np.diff(np.asarray(js)) == 1_000_000)
