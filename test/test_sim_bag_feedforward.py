"""Sim bags record the run's feedforward mode, and `evarobot analyze` takes it over the bag's folder name."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from dds_domains import free_domain
from test_nodes_harness import dds_env

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']


def _controller_statuses(bag: Path) -> list[dict[str, str]]:
    """Key/values of every controller status in the bag's /diagnostics."""
    from evarobot_lowlevel.interfaces import contract
    from evarobot_lowlevel.bag.reader import read_bag

    ts = contract.typestore()
    found = []
    for raw in read_bag(bag, topics=[], raw_topics=['/diagnostics']).topics['/diagnostics'].raw:
        msg = ts.deserialize_cdr(bytes(raw), 'diagnostic_msgs/msg/DiagnosticArray')
        assert msg.status[0].name == contract.DIAGNOSTIC_NAME  # the estimator's status stays first
        found += [{kv.key: kv.value for kv in s.values} for s in msg.status
                  if s.name == contract.CONTROLLER_DIAGNOSTIC_NAME]
    return found


def test_sim_bags_record_the_feedforward_mode_and_analyze_prefers_it(tmp_path: Path) -> None:
    env = dds_env(free_domain())
    # Folder names that say the opposite of the run's setting: the recorded mode must win.
    adaptive_bag, pi_bag = tmp_path / 'pi_alone_run', tmp_path / 'adaptive_looking_run'
    for bag, mode in ((adaptive_bag, 'adaptive'), (pi_bag, 'none')):
        proc = subprocess.run([*EVAROBOT, 'sim', '--duration', '3', '--seed', '1', '--payload', '10', '--set',
                               f'controller.feedforward={mode}', '--bag', str(bag)],
                              env=env, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        statuses = _controller_statuses(bag)
        assert len(statuses) >= 3 and all(s == {'feedforward': mode} for s in statuses), statuses

    report = tmp_path / 'analysis'
    ana = subprocess.run([*EVAROBOT, 'analyze', str(pi_bag), str(adaptive_bag), '--out', str(report)],
                         env=env, capture_output=True, text=True, timeout=300)
    assert ana.returncode == 0, ana.stderr
    runs = json.loads((report / 'metrics.json').read_text())['tracking_pi_vs_adaptive']['runs']
    assert runs['adaptive_looking_run']['feedforward'] == 'none'
    assert runs['pi_alone_run']['feedforward'] == 'adaptive'


def test_both_sim_bag_encoders_write_the_same_feedforward_status(tmp_path: Path) -> None:
    from evarobot_lowlevel.sim.output.write import write_sim_bag
    from evarobot_lowlevel.sim.params import Scenario
    from evarobot_lowlevel.sim.run import simulate

    log = simulate(Scenario().with_overrides({'sim.duration_s': 2.0, 'controller.feedforward': 'nominal'}))
    for fast in (True, False):
        bag = tmp_path / f'bag_{fast}'
        write_sim_bag(bag, log, fast=fast)
        statuses = _controller_statuses(bag)
        assert len(statuses) >= 2 and all(s == {'feedforward': 'nominal'} for s in statuses)
