"""Offline bags carry the estimator's `wants_excitation` in /diagnostics as the live estimator publishes it:
`evarobot sim --bag` from the logged estimates, `evarobot estimate` from its own, the two alike."""

from __future__ import annotations

import json

from dds_domains import free_domain

from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel.bag.reader import read_bag
from evarobot_lowlevel.estimation.wish import excitation_wish

from conftest import evarobot

TARGET_KG = 0.15  # estimator.target_payload_std_kg's default


def wishes(bag: Path) -> dict[str, np.ndarray]:
    """The estimator status's columns of a bag's /diagnostics."""
    return read_bag(bag, ['/diagnostics']).topics['/diagnostics'].cols


@pytest.mark.timeout(300)
def test_sim_and_estimate_bags_say_what_the_estimate_wants(tmp_path: Path) -> None:
    sim, again = tmp_path / 'sim', tmp_path / 'again'
    res = evarobot('sim', '--duration', 25, '--payload', 5, '--noise-std', 0.1, '--set', 'trajectory.excitation=auto',
                   '--bag', sim, domain=free_domain(), timeout=240)
    assert res.returncode == 0, res.stderr
    d = wishes(sim)
    wish = d['wants_excitation']
    assert len(wish) == 26 and set(wish.tolist()) == {0.0, 1.0}, wish  # wanted at first, not once settled
    rule = [excitation_wish(True, s, TARGET_KG, c > 0) for s, c in zip(d['mass_std_kg'], d['candidate'])]
    np.testing.assert_array_equal(wish, np.array(rule, float))
    res = evarobot('estimate', sim, '--out', again, domain=free_domain(), timeout=240)
    assert res.returncode == 0, res.stderr
    np.testing.assert_array_equal(wishes(again)['wants_excitation'], wish)
    # evarobot analyze: the seconds asked (each report holding until the next) and the figure of them.
    res = evarobot('analyze', sim, '--out', tmp_path / 'ana', domain=free_domain(), timeout=240)
    assert res.returncode == 0, res.stderr
    bag_metrics = json.loads((tmp_path / 'ana' / 'metrics.json').read_text())['bags'][0]
    t = d['stamp_ns'] / 1e9
    asked_s = sum(t[i + 1] - t[i] for i in range(len(t) - 1) if wish[i] == 1.0)
    assert bag_metrics['excitation']['asked_s'] == pytest.approx(asked_s, abs=1e-9) and asked_s > 1.0
    assert 'payload_std.png' in bag_metrics['figures'] and (tmp_path / 'ana' / 'payload_std.png').stat().st_size > 1000
