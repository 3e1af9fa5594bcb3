"""The live excitation gate (nodes/excitation.py): on while the estimator's wish is held, fading as the
offline gate fades once it is not, closed when the wish is stale; the estimator's wish rule."""

from __future__ import annotations

import dataclasses
import math

import pytest

H_NS = 1_000_000  # the default 1 ms control period


def gate_of(mode: str, fade_s: float = 0.01, stale_s: float = 2.0):
    from evarobot_lowlevel.nodes.excitation import LiveGate
    from evarobot_lowlevel.sim.params import Scenario
    from evarobot_lowlevel.trajectory.excitation import excitation_constants

    sc = Scenario().with_overrides({'trajectory.excitation': mode, 'trajectory.excitation_fade_s': fade_s})
    xc = excitation_constants(sc.trajectory, sc.limits, math.nan, sc.sim.control_period_s)
    return LiveGate(xc, sc.sim.control_period_s, stale_s)


@pytest.mark.timeout(60)
def test_auto_gate_is_on_while_wished_fades_with_the_offline_decay_and_closes_when_stale() -> None:
    from evarobot_lowlevel.trajectory.excitation import XC_DECAY, XC_GATE_FLOOR

    gate = gate_of('auto')
    assert not gate.step(0) and gate.gate == 0.0  # nothing heard yet
    gate.hear(0, True)
    for k in range(1, 101):
        assert not gate.step(k * H_NS) and gate.gate == 1.0
    gate.hear(100 * H_NS, False)
    decay = gate.xc[XC_DECAY]
    assert decay == pytest.approx(math.exp(-0.001 / 0.01))
    for k in range(1, 20):
        gate.step((100 + k) * H_NS)
        assert gate.gate == pytest.approx(decay**k, rel=1e-12)
    for k in range(20, 200):
        gate.step((100 + k) * H_NS)
    assert gate.gate == 0.0 and decay**199 < XC_GATE_FLOOR
    assert gate.active_s == pytest.approx(0.1 + 0.001 * 6, abs=1e-9)  # 100 steps at 1, then 6 over 0.5
    gate.hear(50 * H_NS, True)  # older than the newest wish: ignored
    gate.step(400 * H_NS)
    assert gate.gate == 0.0
    gate.hear(400 * H_NS, True)
    gate.step(401 * H_NS)
    assert gate.gate == 1.0
    # No wish for more than stale_s of stamp time: closed, said once.
    stale_ns = 400 * H_NS + 2_000_000_000
    assert not gate.step(stale_ns) and gate.gate == 1.0
    assert gate.step(stale_ns + H_NS) and gate.stale
    assert not gate.step(stale_ns + 2 * H_NS) and gate.gate < 1.0


@pytest.mark.timeout(60)
def test_always_is_one_and_applies_the_core_excitation() -> None:
    from evarobot_lowlevel.trajectory.excitation import excite

    gate = gate_of('always')
    assert gate.apply(0.3, 0.5, 0.1) == (0.5, 0.1)  # before the first step: gate 0
    assert not gate.step(5_000_000_000) and gate.gate == 1.0 and not gate.step(9_000_000_000)
    assert not gate.stale  # it needs no wish
    assert gate.apply(0.3, 0.5, 0.1) == excite(0.3, 0.5, 0.1, 1.0, gate.xc) != (0.5, 0.1)


@pytest.mark.timeout(60)
def test_the_published_estimate_rule() -> None:
    from evarobot_lowlevel.estimation.estimator import Estimator
    from evarobot_lowlevel.nodes.excitation import wants_excitation
    from evarobot_lowlevel.sim.params import Scenario

    sc = Scenario()
    est = Estimator(sc.estimator, sc.estimator_model()).estimate()
    assert wants_excitation(est, 0.15)  # no data: a huge std
    settled = dataclasses.replace(est, mass_std_kg=0.1, candidate=False)
    assert not wants_excitation(settled, 0.15) and wants_excitation(settled, 0.05)
    assert wants_excitation(dataclasses.replace(settled, candidate=True), 0.15)
    assert wants_excitation(dataclasses.replace(settled, mass_std_kg=0.0), 0.15)  # paper mode before any data


def paper_estimator(sse: float):
    """A paper-mode Estimator of 1000 samples whose squared prediction errors sum to `sse` (sets its std)."""
    from evarobot_lowlevel.estimation.estimator import Estimator
    from evarobot_lowlevel.estimation.paper import PS_COUNT, PS_SSE_V, PS_SSE_W
    from evarobot_lowlevel.sim.params import Scenario

    sc = Scenario().with_overrides({'estimator.mode': 'paper'})
    est = Estimator(sc.estimator, sc.estimator_model())
    est.state.paper[PS_COUNT], est.state.paper[PS_SSE_V], est.state.paper[PS_SSE_W] = 1000.0, sse, sse
    return sc, est


def loop_wish(sc, est, target_kg: float) -> bool:
    """The closed loop's wish (sim/feed.py `excitation_wanted`, compiled) on the estimator's state, not
    wanted before, with the scenario's thresholds but the payload std target `target_kg`."""
    import numpy as np

    from evarobot_lowlevel.sim.feed import EO_SIZE, estimate_model, excitation_wanted
    from evarobot_lowlevel.trajectory.excitation import excitation_constants

    s = est.state
    em = estimate_model(sc.estimator, sc.estimator_model(), adaptive=False)
    xc = excitation_constants(sc.trajectory, sc.limits, target_kg, sc.sim.control_period_s)
    return bool(excitation_wanted(True, s.paper, s.block, s.eq_v, s.eq_w, s.rc, em, xc, 0.0, np.empty(EO_SIZE)))


@pytest.mark.timeout(120)
def test_published_estimate_rule_is_the_loops_in_paper_mode_also_on_a_held_estimate() -> None:
    """Paper mode's rule needs only the published estimate: what the bags' wants_excitation applies."""
    from evarobot_lowlevel.estimation.paper import PS_THETA
    from evarobot_lowlevel.nodes.excitation import wants_excitation

    for sse in (0.0, 1e-9, 1e-7, 1e-5, 1e-3):
        sc, est = paper_estimator(sse)
        good = est.estimate()
        std = good.mass_std_kg
        assert good.physical and (std == 0.0) == (sse == 0.0)
        targets = (0.0, 0.5 * std, 2.0 * std, 0.15, 1e6)
        wishes = [wants_excitation(good, t) for t in targets]
        assert wishes == [loop_wish(sc, est, t) for t in targets], (sse, std)
        if sse > 0.0:
            assert wishes[1:3] == [True, False]
        # theta_31 = t_s / (m r) < 0: not physical, the last good estimate held, its std too
        est.state.paper[PS_THETA + 4] *= -1.0
        held = est.estimate()
        assert not held.physical and held.mass_std_kg == std and held.payload_kg == good.payload_kg
        assert [wants_excitation(held, t) for t in targets] == [loop_wish(sc, est, t) for t in targets] == [True] * 5


@pytest.mark.timeout(180)
def test_the_live_wish_is_the_loops_kernel_with_its_hysteresis() -> None:
    """EstimatorWish (the estimator node's) on a robust estimator's state equals the loop's kernel called
    with the wish before; fresh, it wants excitation (no data); settled at a low disturbance it does not."""
    import numpy as np

    from evarobot_lowlevel.estimation.estimator import Estimator
    from evarobot_lowlevel.sim.wish import EstimatorWish
    from evarobot_lowlevel.sim.feed import EO_SIZE, excitation_wanted
    from evarobot_lowlevel.sim.params import Scenario
    from evarobot_lowlevel.sim.run import simulate

    sc = Scenario().with_overrides({'trajectory.excitation': 'auto', 'sim.duration_s': 20.0})
    log = simulate(sc)  # the samples a live estimator would get, excitation auto in the loop
    est = Estimator(sc.estimator, sc.estimator_model())
    wish = EstimatorWish(sc)
    assert wish(est.state)  # no data yet
    was, seen = wish.wanted, []
    for k in range(1, len(log.time_s)):
        (vl, vr), (el, er), (v, w) = log.joint_vel_rad_s[k], log.joint_effort_nm[k], log.cmd_vel[k]
        est.update(vl, vr, el, er, v, w, stamp_ns=k * 1_000_000)
        if k % 1000 == 0:
            s = est.state
            expected = excitation_wanted(False, s.paper, s.block, s.eq_v, s.eq_w, s.rc, wish.em, wish.xc, was,
                                         np.empty(EO_SIZE))
            assert wish(s) == (expected > 0.0) and wish.wanted == expected, k
            was = wish.wanted  # the wish and its rule: the next call's hysteresis
            seen.append(expected > 0.0)
    assert seen[0] and not all(seen), seen


@pytest.mark.timeout(120)
def test_the_estimator_node_module_compiles_no_kernel() -> None:
    import subprocess
    import sys

    code = '''
import sys
import numba.core.dispatcher as nd
import evarobot_lowlevel.nodes.excitation as ne
from evarobot_lowlevel.estimation.estimator import Estimate
est = Estimate('robust', 13.5, 0.1, 0.0, 0.3, 0.3, 0.05, 0.01, 0.01, 0.0, 0.0, 2.0, 0, 10, 0, ())
assert not ne.wants_excitation(est, 0.15) and ne.wants_excitation(est, 0.01)
kernels = [(m, k) for m, mod in list(sys.modules.items()) if m.startswith('evarobot_lowlevel')
           for k, v in vars(mod).items() if isinstance(v, nd.Dispatcher)]
loaded = [(m, k) for m, k in kernels if getattr(sys.modules[m], k).signatures]
assert len(kernels) > 20 and not loaded, (len(kernels), loaded)
print(len(kernels))
'''
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=100)
    assert res.returncode == 0, res.stderr
