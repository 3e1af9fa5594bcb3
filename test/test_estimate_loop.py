"""`replay.estimate.run_estimator` (the compiled loop, estimation.stream.run_samples) against the streaming
class driven one sample at a time, as estimator_node and the streaming loop drive it."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel.replay.estimate import publish_every, read_input, run_estimator
from evarobot_lowlevel.replay.inputs import estimator_inputs
from evarobot_lowlevel.sim.output.write import write_sim_bag
from evarobot_lowlevel.estimation.estimator import Estimator
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate

CASES = {
    'robust, payload change': {'payload.mass_kg': 2.0, 'payload.changes': '3:9'},
    'paper': {'estimator.mode': 'paper', 'payload.mass_kg': 6.0},
    'robust, 100 Hz, jitter, no effort': {'joint_states.rate_hz': 100.0, 'joint_states.stamp_jitter_s': 0.0005,
                                          'joint_states.effort': False},
    'paper, jitter, no effort': {'estimator.mode': 'paper', 'joint_states.stamp_jitter_s': 0.0001,
                                 'joint_states.effort': False},
}


def one_at_a_time(inp: dict[str, np.ndarray], scenario: Scenario) -> tuple[list[int], list[object]]:
    """The estimates of Estimator.update per sample and Estimator.estimate at the publish times."""
    est = Estimator(scenario.estimator, scenario.estimator_model())
    every_ns = int(round(publish_every(scenario) * scenario.sim.control_period_s * 1e9))
    end_ns = int(round(scenario.sim.duration_s * 1e9))
    keys = ('vel_left', 'vel_right', 'effort_left', 'effort_right', 'v_ref', 'w_ref', 'stamp_ns', 'volt_left',
            'volt_right', 'volt_count')
    rows, out = [], []
    next_ns = first_ns = None
    for i, (vl, vr, el, er, v, w, stamp, ul, ur, un) in enumerate(zip(*(inp[k].tolist() for k in keys))):
        if un:
            est.add_voltage(ul, ur, un)
        if el != el and er != er:
            el = er = None
        est.update(vl, vr, el, er, v, w, stamp_ns=stamp)
        if next_ns is None:
            next_ns = first_ns = stamp
        if stamp >= next_ns or stamp - first_ns >= end_ns:
            out.append(est.estimate())
            rows.append(i)
            while next_ns <= stamp:
                next_ns += every_ns
    return rows, out


def same(a: object, b: object) -> bool:
    """Bit for bit (NaN equal to NaN)."""
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))
    return type(a) is type(b) and a == b


def assert_same_estimates(ours: list[object], theirs: list[object]) -> None:
    """Every field of every estimate bit for bit."""
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs):
        for field in dataclasses.fields(a):  # type: ignore[arg-type]
            assert same(getattr(a, field.name), getattr(b, field.name)), (field.name, a, b)


@pytest.mark.parametrize('name', list(CASES))
def test_compiled_loop_is_bit_for_bit_the_class_per_sample(name: str, tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = Scenario().with_overrides({'sim.duration_s': 6.0, **CASES[name]})
    write_sim_bag(tmp_path / 'bag', simulate(scenario), 'mcap')
    bag = read_input(tmp_path / 'bag', copy=False)
    inp = estimator_inputs(bag)
    # a few bad samples: NaN speed, a stamp going back, no voltage count
    inp['vel_left'][100] = math.nan
    inp['stamp_ns'][200] = inp['stamp_ns'][199] - 1
    inp['volt_count'][300] = 0
    rows, expected = one_at_a_time(inp, scenario)
    from evarobot_lowlevel.replay import estimate as be
    monkeypatch.setattr(be, 'estimator_inputs', lambda _bag: inp)  # the same edited inputs for the compiled loop
    got = run_estimator(bag, scenario)
    assert len(expected) > 100
    assert got.t_ns.tolist() == inp['t_ns'][rows].tolist()
    assert expected[-1].rejected >= 2  # type: ignore[attr-defined]
    assert_same_estimates(got.estimates, expected)


def test_small_pieces_give_what_one_piece_gives(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = Scenario().with_overrides({'sim.duration_s': 3.0})
    write_sim_bag(tmp_path / 'bag', simulate(scenario), 'mcap')
    bag = read_input(tmp_path / 'bag', copy=False)
    whole = run_estimator(bag, scenario)
    from evarobot_lowlevel.replay import estimate as be
    monkeypatch.setattr(be, 'CHUNK', 7)  # the snapshot buffer fills inside a piece of samples
    pieces = run_estimator(bag, scenario)
    assert pieces.t_ns.tolist() == whole.t_ns.tolist()
    assert_same_estimates(pieces.estimates, whole.estimates)
