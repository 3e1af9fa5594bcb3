"""Parameters fixed after start are read-only; choices are checked at start and at run time."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from dds_domains import free_domain
from test_nodes_harness import Nodes, Probe

pytest.importorskip('rclpy')


def _clients(probe: Probe, names: tuple[str, ...]) -> dict:
    """SetParameters clients of the nodes, created together and given time to match both ways (a request
    sent the moment a service looks ready can lose its reply: the server may not know the client yet)."""
    from rcl_interfaces.srv import SetParameters

    clients = {n: probe.node.create_client(SetParameters, f'/{n}/set_parameters') for n in names}
    assert probe.spin_until(lambda: all(c.service_is_ready() for c in clients.values()), 60)
    probe.spin_until(lambda: False, 1.0)
    return clients


def _set(probe: Probe, client, name: str, value):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    future = client.call_async(SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
    assert probe.spin_until(future.done, 30), name
    return future.result().results[0]


def test_fixed_parameters_are_read_only_and_choices_checked_at_run_time(tmp_path: Path) -> None:
    domain = free_domain()
    nodes, probe = Nodes(domain, tmp_path), Probe(domain)
    try:
        nodes.start('plant_node', {'autostart': False})
        nodes.start('recorder_node', {'bag_path': str(tmp_path / 'bag')})
        nodes.start('estimator_node', {})
        clients = _clients(probe, ('plant', 'recorder', 'estimator'))
        for node, name, value in (('plant', 'mode', 'warp'), ('plant', 'mode', 'realtime'),
                                  ('plant', 'real_time_factor', 2.0), ('plant', 'motor.gear_ratio', 20.0),
                                  ('recorder', 'bag_path', str(tmp_path / 'other'))):
            result = _set(probe, clients[node], name, value)
            assert not result.successful and 'read-only' in result.reason, (node, name, result.reason)
        bad = _set(probe, clients['estimator'], 'estimator.mode', 'warp')
        assert not bad.successful and 'estimator.mode' in bad.reason and 'robust' in bad.reason, bad.reason
        good = _set(probe, clients['estimator'], 'estimator.mode', 'paper')
        assert good.successful
        assert probe.spin_until(lambda: 'restarted in paper mode' in nodes.log('estimator_node'), 10)
    finally:
        nodes.stop()
        probe.close()
    assert not (tmp_path / 'other').exists()


def test_bad_choice_at_start_is_one_line_and_exit_2(tmp_path: Path) -> None:
    nodes = Nodes(free_domain(), tmp_path)
    proc = nodes.start('plant_node', {'mode': 'warp'})
    try:
        assert proc.wait(timeout=60) == 2
    except subprocess.TimeoutExpired:
        nodes.stop()
        raise
    log = nodes.log('plant_node')
    assert "mode = 'warp' is invalid: must be one of lockstep|realtime|async" in log and 'Traceback' not in log


@pytest.mark.timeout(300)
def test_every_declared_parameter_is_the_tables(tmp_path: Path) -> None:
    """What each node declares at run time is nodes/parameter_table.py's: names, defaults, descriptions,
    ranges and read-only flags (rclpy's own parameters aside)."""
    import dataclasses

    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from evarobot_lowlevel.nodes.controller_node import ControllerNode
    from evarobot_lowlevel.nodes.estimator_node import EstimatorNode
    from evarobot_lowlevel.nodes.parameter_table import NODES
    from evarobot_lowlevel.nodes.plant_node import PlantNode
    from evarobot_lowlevel.nodes.recorder_node import RecorderNode
    from evarobot_lowlevel.nodes.trajectory_node import TrajectoryNode
    from evarobot_lowlevel.sim.params import COMPONENTS

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain())
    nodes = []
    try:
        bare = Node('bare', context=context)
        nodes = [bare, *(cls(context=context) for cls in (PlantNode, ControllerNode, EstimatorNode, TrajectoryNode))]
        nodes.append(RecorderNode(context=context, parameter_overrides=[Parameter('bag_path', value=str(tmp_path / 'bag'))]))
        rclpy_own = set(bare._parameters)
        assert 'use_sim_time' in rclpy_own
        for node in nodes[1:]:
            table = NODES[node.get_name()]
            core = [COMPONENTS[s].qualified(f.name) for s in table.sections for f in dataclasses.fields(COMPONENTS[s])]
            assert set(node._parameters) - rclpy_own == {s.name for s in table.local} | set(core), node.get_name()
            for spec in table.local:
                desc = node.describe_parameter(spec.name)
                value = node.get_parameter(spec.name).value
                assert (desc.description, desc.additional_constraints, desc.read_only) == \
                    (spec.doc, spec.allowed(), spec.read_only), spec.name
                assert value == spec.default or spec.name == 'bag_path', spec.name
                ranges = [(r.from_value, r.to_value) for r in (*desc.floating_point_range, *desc.integer_range)]
                assert ranges == ([(spec.low, spec.high)] if spec.low is not None else []), spec.name
            for name in core:
                assert node.describe_parameter(name).read_only == (not table.live(name)), name
    finally:
        for n in reversed(nodes):
            getattr(n, 'close', lambda: None)()
            n.destroy_node()
        rclpy.shutdown(context=context)


@pytest.mark.timeout(300)
def test_command_line_values_win_over_the_shipped_file() -> None:
    """`--params-file config/evarobot.yaml -p NAME:=VALUE` sets NAME, node-local or core (the shipped file
    has no active node entry, which ROS 2 would apply over every `-p`)."""
    import rclpy

    from conftest import ROOT
    from evarobot_lowlevel.nodes.plant_node import PlantNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain(), args=[
        '--ros-args', '--params-file', str(ROOT / 'config' / 'evarobot.yaml'), '-p', 'wait_for_subscribers:=0',
        '-p', 'mode:=async', '-p', 'payload.mass_kg:=4.5'])
    node = None
    try:
        node = PlantNode(context=context, namespace='robot7')
        assert (node.wait_for_subscribers, node.mode, node.scenario.payload.mass_kg) == (0, 'async', 4.5)
        assert node.get_parameter('motor.gear_ratio').value == 14.0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.shutdown(context=context)


@pytest.mark.timeout(120)
def test_a_start_value_under_a_deprecated_name_is_the_name_nows(capfd: pytest.CaptureFixture[str]) -> None:
    """`-p estimator.change_threshold:=3.0` over the shipped file (which has the names now) sets
    `estimator.robust.change.threshold`; the old name is not declared."""
    import rclpy
    from rclpy.node import Node

    from conftest import ROOT
    from evarobot_lowlevel.nodes.ros_parameters import declare_sections

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain(), args=[
        '--ros-args', '--params-file', str(ROOT / 'config' / 'evarobot.yaml'),
        '-p', 'estimator.change_threshold:=3.0', '-p', 'estimator.robust.drift.alarm:=5.0'])
    node = None
    try:
        node = Node('names', context=context)
        declare_sections(node, ['estimator'])
        assert node.get_parameter('estimator.robust.change.threshold').value == 3.0
        assert node.get_parameter('estimator.robust.drift.alarm').value == 5.0
        assert node.get_parameter('estimator.robust.change.window_s').value == 3.0  # the shipped default
        assert not node.has_parameter('estimator.change_threshold')
        assert 'estimator.change_threshold is deprecated, read as estimator.robust.change.threshold' in \
            capfd.readouterr().err
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.shutdown(context=context)
