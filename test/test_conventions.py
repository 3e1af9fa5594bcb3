"""ROS conventions of the live graph: per-robot diagnostic names, rosbag2's QoS, teleop bags, parameters."""

from __future__ import annotations

from dds_domains import free_domain

import collections
import json
import subprocess
import sys
from pathlib import Path

import pytest

from test_nodes_harness import dds_env

pytest.importorskip('rclpy')

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']


def _statuses(bag: Path) -> list[tuple[str, str, dict[str, str]]]:
    """(name, hardware_id, values) of every status on a bag's /diagnostics."""
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for conn, _, raw in reader.messages(connections=conns):
            for st in reader.deserialize(raw, conn.msgtype).status:
                out.append((st.name, st.hardware_id, {kv.key: kv.value for kv in st.values}))
    return out


@pytest.mark.timeout(150)
def test_two_robots_share_no_diagnostic_status(tmp_path: Path) -> None:
    """Two robots in one run: every status is named by its node's full name with the robot's hardware_id,
    none is shared, and each bag folder is named after its robot's namespace."""
    bag = tmp_path / 'bags'
    cmd = [*EVAROBOT, 'run', '--duration', '2.5', '--quiet', '--namespace', 'robot1', '--namespace', 'robot2',
           '--robot-payload', '0', '--robot-payload', '10', '--set', 'controller.feedforward=adaptive',  # its status too
           '--bag', str(bag), '--json', str(tmp_path / 'r.json')]
    proc = subprocess.run(cmd, env=dds_env(free_domain()), capture_output=True, text=True, timeout=140)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in bag.iterdir()) == ['robot1', 'robot2']
    robots = json.loads((tmp_path / 'r.json').read_text())['robots']
    assert [r['bag'] for r in robots] == [str(bag / 'robot1'), str(bag / 'robot2')]
    statuses = _statuses(bag / 'robot1')  # /diagnostics is global: robot1's bag holds both robots' statuses
    by_name: dict[str, set[tuple[str, str]]] = collections.defaultdict(set)
    for name, hw, values in statuses:
        by_name[name].add((hw, values.get('namespace', '')))
    for ns in ('robot1', 'robot2'):
        for node in ('plant', 'controller', 'estimator', 'recorder'):
            assert f'/{ns}/{node}' in by_name, (ns, node, sorted(by_name))
    for name, owners in by_name.items():
        ns = name.split('/')[1]
        assert {hw for hw, _ in owners} == {ns}, (name, owners)  # one robot's hardware_id per name
        assert {v for _, v in owners} <= {'', f'/{ns}'}, (name, owners)  # and only that robot's values
    last = {ns: [float(v['payload_kg']) for n, _, v in statuses if n == f'/{ns}/estimator'][-1]
            for ns in ('robot1', 'robot2')}
    assert last['robot1'] < 5.0 < last['robot2'], last  # 0 kg and 10 kg, each under its own name


def test_status_names_of_the_contract() -> None:
    """Full names per namespace; legacy names are the root robot's."""
    from evarobot_lowlevel.bag import contract

    assert contract.status_name('', 'estimator') == '/estimator' == contract.DIAGNOSTIC_NAME
    assert contract.status_name('/robot1/', 'plant') == '/robot1/plant'
    assert contract.hardware_id('/') == 'evarobot' and contract.hardware_id('/a/b') == 'a/b'
    assert contract.is_status_of('/robot1/estimator', 'estimator', '/robot1')
    assert not contract.is_status_of('/robot2/estimator', 'estimator', '/robot1')
    assert not contract.is_status_of('/robot1/estimator: joint_states guard', 'estimator')
    assert contract.is_status_of('evarobot_lowlevel/estimator', 'estimator', '/')
    assert not contract.is_status_of('evarobot_lowlevel/estimator', 'estimator', '/robot1')
