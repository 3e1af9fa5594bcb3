"""What no estimator can see (issue 29): a model error that is a pure torque scale gives the same data as a
nominal motor on a robot whose masses, inertias, frictions and disturbance are all scaled.

Two pairs, each simulated offline on the same seeds (figure eight, 60 s, default disturbance, ideal
encoders at 1 kHz), every other parameter at its default:

- R_a x 1.25, joint_states without effort (torque from the voltage), against the nominal R_a with
  L_a / 1.25 (the same L/R), rotor inertia, motor viscous friction and disturbance x 1.25, and the
  payload's mass, CoM and own inertia chosen so that the total mass, first moment and J_t about P are
  1.25 x the first robot's. Then i_B = 1.25 i_A and every torque, force and motion is the same.
- K_t x 0.9, effort as the model's K_t x the measured current, against the nominal K_t with rotor
  inertia, viscous friction, disturbance and the mass properties / 0.9: the currents, hence the reported
  efforts, are the same, and so is the motion.

Printed per pair and seed: the largest difference in the wheel speeds (rad/s), the voltages (V), the
reported efforts (N m), the payload estimate and its std (kg), J_t (kg m^2), and the RMS of the
prediction errors e_v, e_w; and the two robots' true payloads. Equal data, equal estimates and equal
residuals, different truths: the mismatch cannot be flagged from the data, only by knowing the mass
(calibration, docs/calibration.md).

    .venv/bin/python bench/bench_mismatch_identifiability.py [--seeds 3] [--duration 60] [--markdown]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from evarobot_lowlevel.model.params import mass_properties
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate

NOMINAL = Scenario()
FIRST_SEED = 9500
TOLERANCE = 1e-6  # relative: the largest difference over the largest value of each signal


def scaled_robot(base: Scenario, scale: float) -> dict[str, float]:
    """Payload, rotor, friction and disturbance overrides that make every mass, inertia, friction and
    disturbance torque of `base`'s plant `scale` times as large (the model untouched)."""
    robot, payload, motor = base.robot, base.payload, base.motor
    mp = mass_properties(robot, payload)
    p_b = scale * mp.mass_kg - robot.mass_kg
    first = scale * mp.mass_kg * mp.com_x_m - robot.mass_kg * robot.com_x_m
    c_b = first / p_b
    j_b = scale * mp.inertia_p_kg_m2 - robot.inertia_kg_m2 - robot.mass_kg * robot.com_x_m**2 - p_b * c_b**2
    return {'payload.mass_kg': p_b, 'payload.com_x_m': c_b, 'payload.inertia_kg_m2': j_b,
            'plant.motor.rotor_inertia_kg_m2': scale * motor.rotor_inertia_kg_m2,
            'plant.motor.viscous_friction_nm_s_per_rad': scale * motor.viscous_friction_nm_s_per_rad,
            'disturbance.std_nm': scale * base.disturbance.std_nm}


def pairs(seed: int, duration_s: float) -> list[tuple[str, Scenario, Scenario]]:
    """(name, mismatched robot, its nominal-motor twin) for one seed."""
    common = {'sim.duration_s': duration_s, 'disturbance.seed': seed, 'payload.mass_kg': 5.0 * (seed % 3)}
    base = NOMINAL.with_overrides(common)
    motor = NOMINAL.motor
    r_hot = base.with_overrides({'joint_states.effort': False,
                                 'plant.motor.resistance_ohm': 1.25 * motor.resistance_ohm})
    r_twin = base.with_overrides({'joint_states.effort': False, **scaled_robot(base, 1.25),
                                  'plant.motor.inductance_h': motor.inductance_h / 1.25})
    kt_low = base.with_overrides({'plant.motor.torque_constant_nm_per_a': 0.9 * motor.torque_constant_nm_per_a})
    kt_twin = base.with_overrides(scaled_robot(base, 1.0 / 0.9))
    return [('R_a x 1.25, no effort', r_hot, r_twin), ('K_t x 0.9, effort = model K_t x current', kt_low, kt_twin)]


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a - b| over the largest |a|."""
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300))


def compare(a: Scenario, b: Scenario) -> dict[str, float]:
    """Largest differences of the data and the estimates of two runs, relative to the signal's size."""
    la, lb = simulate(a), simulate(b)
    ea, eb = la.estimates, lb.estimates
    out = {'speeds': _rel(la.joint_vel_rad_s, lb.joint_vel_rad_s), 'voltages': _rel(la.voltage_v, lb.voltage_v)}
    if a.joint_states.effort:
        out['efforts'] = _rel(la.joint_effort_nm, lb.joint_effort_nm)
    late = ea.time_s >= 1.0
    for name in ('payload_kg', 'mass_std_kg', 'inertia_kg_m2', 'e_v', 'e_w'):
        out[name] = _rel(getattr(ea, name)[late], getattr(eb, name)[late])
    out['payload_a_kg'], out['payload_b_kg'] = float(ea.payload_kg[-1]), float(eb.payload_kg[-1])
    out['truth_a_kg'], out['truth_b_kg'] = a.payload.mass_kg, b.payload.mass_kg
    return out


def main() -> int:
    """Print the comparison; exit 1 when a pair's data or estimates differ beyond TOLERANCE."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=3)
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--markdown', action='store_true')
    args = parser.parse_args()
    keys = ('speeds', 'voltages', 'efforts', 'payload_kg', 'mass_std_kg', 'inertia_kg_m2', 'e_v', 'e_w')
    head = ['pair', 'seed', *[f'{k} rel. diff' for k in keys], 'payload est. A / B kg', 'true payload A / B kg']
    sep = ' | ' if args.markdown else '  '
    print(('| ' if args.markdown else '') + sep.join(head) + (' |' if args.markdown else ''))
    if args.markdown:
        print('|' + '---|' * len(head))
    worst = 0.0
    for s in range(args.seeds):
        seed = FIRST_SEED + s
        for name, a, b in pairs(seed, args.duration):
            d = compare(a, b)
            vals = [f'{d[k]:.1e}' if k in d else '-' for k in keys]
            worst = max(worst, *(d[k] for k in keys if k in d))
            row = [name, str(seed), *vals, f"{d['payload_a_kg']:.3f} / {d['payload_b_kg']:.3f}",
                   f"{d['truth_a_kg']:.3f} / {d['truth_b_kg']:.3f}"]
            print(('| ' if args.markdown else '') + sep.join(row) + (' |' if args.markdown else ''))
            sys.stdout.flush()
    print(f'largest relative difference {worst:.1e} (tolerance {TOLERANCE:g})')
    return 0 if worst <= TOLERANCE else 1


if __name__ == '__main__':
    sys.exit(main())
