"""/odom's covariances: the documented formula (interfaces/odom_covariance.py), and the same values in an offline
bag and from the live plant."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel.interfaces.odom_covariance import VARIANCE_FLOOR, OdomNoise

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']
SETTINGS = {'encoder.counts_per_rev': 2464, 'plant.left.wheel_radius_m': 0.0877, 'trajectory.kind': 'circle'}


@pytest.mark.timeout(60)
def test_formula_by_hand() -> None:
    """2464 counts per turn, r = 0.086 m, L = 0.3175 m, a left wheel 2 % large, /odom every 20 ms."""
    noise = OdomNoise.from_flat(SETTINGS, 0.02)
    q, r, sep = 2 * math.pi / 2464, 0.086, 0.3175
    assert (noise.count_rad, noise.wheel_radius_m, noise.wheel_separation_m) == (q, r, sep)
    assert noise.slip == pytest.approx(0.0877 / 0.086 - 1.0, rel=1e-12)
    k = noise.slip
    pose, twist = noise.covariances([0.5, 0.0], [0.0, 1.0], [[10.0, 10.0], [-3.0, 3.0]])
    # Driving straight at 0.5 m/s, both wheels at 10 rad: d = 0.86 m.
    travel = r * r * q * q / 12 + (k * 0.86) ** 2
    yaw = 2 * travel / sep**2
    assert pose[0, 0] == pose[0, 7] == pytest.approx(travel / 2 + 0.86**2 * yaw / 2 + VARIANCE_FLOOR, rel=1e-12)
    assert pose[0, 35] == pytest.approx(yaw + VARIANCE_FLOOR, rel=1e-12)
    wheel = 2 * q * q / 12 / 0.02**2 + (k * 0.5 / r) ** 2
    assert twist[0, 0] == pytest.approx(r * r * 2 * wheel / 4 + VARIANCE_FLOOR, rel=1e-12)
    assert twist[0, 35] == pytest.approx(r * r * 2 * wheel / sep**2 + VARIANCE_FLOOR, rel=1e-12)
    assert twist[0, 5] == twist[0, 30] == 0.0  # equal wheel speeds: v and w uncorrelated
    # Turning on the spot: the wheels' speeds are opposite, of one size, so their variances are equal.
    assert twist[1, 5] == pytest.approx(0.0, abs=1e-18)
    for cov in (pose, twist):
        assert np.all(cov[:, [14, 21, 28]] == VARIANCE_FLOOR)  # z, roll, pitch: the plane's
        assert np.all(cov.reshape(-1, 6, 6) == cov.reshape(-1, 6, 6).transpose(0, 2, 1))
    # Ideal encoders and the plant the model: only the floor.
    pose, twist = OdomNoise.from_flat({}, 0.02).covariances([0.5], [0.3], [[4.0, 5.0]])
    assert np.all(pose[0, [0, 7, 14, 21, 28, 35]] == VARIANCE_FLOOR) and np.count_nonzero(pose) == 6
    assert np.all(twist[0, [0, 7, 14, 21, 28, 35]] == VARIANCE_FLOOR) and np.count_nonzero(twist) == 6


def _odom(bag: Path) -> dict[int, tuple[np.ndarray, np.ndarray, tuple[float, float]]]:
    """stamp ns -> (pose covariance, twist covariance, (v, w)) of every /odom, with the official readers."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = {}
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as f:
            for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    topics=['/odom']):
                out[m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec] = (
                    np.array(m.pose.covariance), np.array(m.twist.covariance),
                    (m.twist.twist.linear.x, m.twist.twist.angular.z))
    return out


def _wheels(bag: Path) -> dict[int, list[float]]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = {}
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as f:
            for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    topics=['/joint_states']):
                out[m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec] = list(m.position)
    return out


def _check_formula(bag: Path) -> dict[int, tuple[np.ndarray, np.ndarray, tuple[float, float]]]:
    """Every /odom's covariances are the formula's at its own speeds and the wheel positions of its step."""
    odom, wheels = _odom(bag), _wheels(bag)
    noise = OdomNoise.from_flat(SETTINGS, 0.02)
    assert len(odom) > 50
    moving = 0
    for stamp, (pose, twist, (v, w)) in odom.items():
        expected = noise.covariances([v], [w], [wheels[stamp]])
        assert np.array_equal(pose, expected[0][0]) and np.array_equal(twist, expected[1][0])
        moving += pose[0] > 1e-8
    assert moving > len(odom) // 2  # the pose variance grows with the travel
    return odom


@pytest.mark.timeout(600)
def test_sim_bag_and_live_plant_give_the_same_covariances(tmp_path: Path) -> None:
    pytest.importorskip('rclpy')
    from dds_domains import free_domain
    from test_nodes_harness import dds_env

    sets = [arg for name, value in SETTINGS.items() for arg in ('--set', f'{name}={value}')]
    sim = subprocess.run([*EVAROBOT, 'sim', '--duration', '2', '--bag', str(tmp_path / 'sim'), *sets],
                         capture_output=True, text=True, timeout=300)
    assert sim.returncode == 0, sim.stderr
    live = subprocess.run([*EVAROBOT, 'run', '--duration', '2', '--quiet', '--bag', str(tmp_path / 'live'), *sets],
                          capture_output=True, text=True, timeout=540, env=dds_env(free_domain()))
    assert live.returncode == 0, live.stderr[-3000:]
    offline, online = _check_formula(tmp_path / 'sim'), _check_formula(tmp_path / 'live')
    common = sorted(set(offline) & set(online))
    assert len(common) > 50
    for stamp in common:
        assert np.allclose(offline[stamp][0], online[stamp][0], rtol=1e-6, atol=0.0)
        assert np.allclose(offline[stamp][1], online[stamp][1], rtol=1e-6, atol=0.0)
