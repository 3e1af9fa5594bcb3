# The 10 000-run study of issue 34: 100 cases (10 disturbance levels x 10 joint_states rates) x 100 seeds,
# one payload, 60 s each (docs/studies.md, "Measured").
#   evarobot study bench/studies/ten_thousand.yaml --out /tmp/ten-thousand
name: ten_thousand
duration_s: 60
base:
  estimator.mode: robust
cases:
  "std 0.02 N·m, 100 Hz": {disturbance.std_nm: 0.02, joint_states.rate_hz: 100.0}
  "std 0.02 N·m, 200 Hz": {disturbance.std_nm: 0.02, joint_states.rate_hz: 200.0}
  "std 0.02 N·m, 300 Hz": {disturbance.std_nm: 0.02, joint_states.rate_hz: 300.0}
  "std 0.02 N·m, 400 Hz": {disturbance.std_nm: 0.02, joint_states.rate_hz: 400.0}
  "std 0.02 N·m, 500 Hz": {disturbance.std_nm: 0.02, joint_states.rate_hz: 500.0}
  "std 0.02 N·m, 600 Hz": {disturbance.std_nm: 0.02, joint_states.rate_hz: 600.0}
  "std 0.02 N·m, 700 Hz": {disturbance.std_nm: 0.02, joint_states.rate_hz: 700.0}
  "std 0.02 N·m, 800 Hz": {disturbance.std_nm: 0.02, joint_states.rate_hz: 800.0}
  "std 0.02 N·m, 900 Hz": {disturbance.std_nm: 0.02, joint_states.rate_hz: 900.0}
  "std 0.02 N·m, 1000 Hz": {disturbance.std_nm: 0.02, joint_states.rate_hz: 1000.0}
  "std 0.04 N·m, 100 Hz": {disturbance.std_nm: 0.04, joint_states.rate_hz: 100.0}
  "std 0.04 N·m, 200 Hz": {disturbance.std_nm: 0.04, joint_states.rate_hz: 200.0}
  "std 0.04 N·m, 300 Hz": {disturbance.std_nm: 0.04, joint_states.rate_hz: 300.0}
  "std 0.04 N·m, 400 Hz": {disturbance.std_nm: 0.04, joint_states.rate_hz: 400.0}
  "std 0.04 N·m, 500 Hz": {disturbance.std_nm: 0.04, joint_states.rate_hz: 500.0}
  "std 0.04 N·m, 600 Hz": {disturbance.std_nm: 0.04, joint_states.rate_hz: 600.0}
  "std 0.04 N·m, 700 Hz": {disturbance.std_nm: 0.04, joint_states.rate_hz: 700.0}
  "std 0.04 N·m, 800 Hz": {disturbance.std_nm: 0.04, joint_states.rate_hz: 800.0}
  "std 0.04 N·m, 900 Hz": {disturbance.std_nm: 0.04, joint_states.rate_hz: 900.0}
  "std 0.04 N·m, 1000 Hz": {disturbance.std_nm: 0.04, joint_states.rate_hz: 1000.0}
  "std 0.06 N·m, 100 Hz": {disturbance.std_nm: 0.06, joint_states.rate_hz: 100.0}
  "std 0.06 N·m, 200 Hz": {disturbance.std_nm: 0.06, joint_states.rate_hz: 200.0}
  "std 0.06 N·m, 300 Hz": {disturbance.std_nm: 0.06, joint_states.rate_hz: 300.0}
  "std 0.06 N·m, 400 Hz": {disturbance.std_nm: 0.06, joint_states.rate_hz: 400.0}
  "std 0.06 N·m, 500 Hz": {disturbance.std_nm: 0.06, joint_states.rate_hz: 500.0}
  "std 0.06 N·m, 600 Hz": {disturbance.std_nm: 0.06, joint_states.rate_hz: 600.0}
  "std 0.06 N·m, 700 Hz": {disturbance.std_nm: 0.06, joint_states.rate_hz: 700.0}
  "std 0.06 N·m, 800 Hz": {disturbance.std_nm: 0.06, joint_states.rate_hz: 800.0}
  "std 0.06 N·m, 900 Hz": {disturbance.std_nm: 0.06, joint_states.rate_hz: 900.0}
  "std 0.06 N·m, 1000 Hz": {disturbance.std_nm: 0.06, joint_states.rate_hz: 1000.0}
  "std 0.08 N·m, 100 Hz": {disturbance.std_nm: 0.08, joint_states.rate_hz: 100.0}
  "std 0.08 N·m, 200 Hz": {disturbance.std_nm: 0.08, joint_states.rate_hz: 200.0}
  "std 0.08 N·m, 300 Hz": {disturbance.std_nm: 0.08, joint_states.rate_hz: 300.0}
  "std 0.08 N·m, 400 Hz": {disturbance.std_nm: 0.08, joint_states.rate_hz: 400.0}
  "std 0.08 N·m, 500 Hz": {disturbance.std_nm: 0.08, joint_states.rate_hz: 500.0}
  "std 0.08 N·m, 600 Hz": {disturbance.std_nm: 0.08, joint_states.rate_hz: 600.0}
  "std 0.08 N·m, 700 Hz": {disturbance.std_nm: 0.08, joint_states.rate_hz: 700.0}
  "std 0.08 N·m, 800 Hz": {disturbance.std_nm: 0.08, joint_states.rate_hz: 800.0}
  "std 0.08 N·m, 900 Hz": {disturbance.std_nm: 0.08, joint_states.rate_hz: 900.0}
  "std 0.08 N·m, 1000 Hz": {disturbance.std_nm: 0.08, joint_states.rate_hz: 1000.0}
  "std 0.10 N·m, 100 Hz": {disturbance.std_nm: 0.1, joint_states.rate_hz: 100.0}
  "std 0.10 N·m, 200 Hz": {disturbance.std_nm: 0.1, joint_states.rate_hz: 200.0}
  "std 0.10 N·m, 300 Hz": {disturbance.std_nm: 0.1, joint_states.rate_hz: 300.0}
  "std 0.10 N·m, 400 Hz": {disturbance.std_nm: 0.1, joint_states.rate_hz: 400.0}
  "std 0.10 N·m, 500 Hz": {disturbance.std_nm: 0.1, joint_states.rate_hz: 500.0}
  "std 0.10 N·m, 600 Hz": {disturbance.std_nm: 0.1, joint_states.rate_hz: 600.0}
  "std 0.10 N·m, 700 Hz": {disturbance.std_nm: 0.1, joint_states.rate_hz: 700.0}
  "std 0.10 N·m, 800 Hz": {disturbance.std_nm: 0.1, joint_states.rate_hz: 800.0}
  "std 0.10 N·m, 900 Hz": {disturbance.std_nm: 0.1, joint_states.rate_hz: 900.0}
  "std 0.10 N·m, 1000 Hz": {disturbance.std_nm: 0.1, joint_states.rate_hz: 1000.0}
  "std 0.12 N·m, 100 Hz": {disturbance.std_nm: 0.12, joint_states.rate_hz: 100.0}
  "std 0.12 N·m, 200 Hz": {disturbance.std_nm: 0.12, joint_states.rate_hz: 200.0}
  "std 0.12 N·m, 300 Hz": {disturbance.std_nm: 0.12, joint_states.rate_hz: 300.0}
  "std 0.12 N·m, 400 Hz": {disturbance.std_nm: 0.12, joint_states.rate_hz: 400.0}
  "std 0.12 N·m, 500 Hz": {disturbance.std_nm: 0.12, joint_states.rate_hz: 500.0}
  "std 0.12 N·m, 600 Hz": {disturbance.std_nm: 0.12, joint_states.rate_hz: 600.0}
  "std 0.12 N·m, 700 Hz": {disturbance.std_nm: 0.12, joint_states.rate_hz: 700.0}
  "std 0.12 N·m, 800 Hz": {disturbance.std_nm: 0.12, joint_states.rate_hz: 800.0}
  "std 0.12 N·m, 900 Hz": {disturbance.std_nm: 0.12, joint_states.rate_hz: 900.0}
  "std 0.12 N·m, 1000 Hz": {disturbance.std_nm: 0.12, joint_states.rate_hz: 1000.0}
  "std 0.14 N·m, 100 Hz": {disturbance.std_nm: 0.14, joint_states.rate_hz: 100.0}
  "std 0.14 N·m, 200 Hz": {disturbance.std_nm: 0.14, joint_states.rate_hz: 200.0}
  "std 0.14 N·m, 300 Hz": {disturbance.std_nm: 0.14, joint_states.rate_hz: 300.0}
  "std 0.14 N·m, 400 Hz": {disturbance.std_nm: 0.14, joint_states.rate_hz: 400.0}
  "std 0.14 N·m, 500 Hz": {disturbance.std_nm: 0.14, joint_states.rate_hz: 500.0}
  "std 0.14 N·m, 600 Hz": {disturbance.std_nm: 0.14, joint_states.rate_hz: 600.0}
  "std 0.14 N·m, 700 Hz": {disturbance.std_nm: 0.14, joint_states.rate_hz: 700.0}
  "std 0.14 N·m, 800 Hz": {disturbance.std_nm: 0.14, joint_states.rate_hz: 800.0}
  "std 0.14 N·m, 900 Hz": {disturbance.std_nm: 0.14, joint_states.rate_hz: 900.0}
  "std 0.14 N·m, 1000 Hz": {disturbance.std_nm: 0.14, joint_states.rate_hz: 1000.0}
  "std 0.16 N·m, 100 Hz": {disturbance.std_nm: 0.16, joint_states.rate_hz: 100.0}
  "std 0.16 N·m, 200 Hz": {disturbance.std_nm: 0.16, joint_states.rate_hz: 200.0}
  "std 0.16 N·m, 300 Hz": {disturbance.std_nm: 0.16, joint_states.rate_hz: 300.0}
  "std 0.16 N·m, 400 Hz": {disturbance.std_nm: 0.16, joint_states.rate_hz: 400.0}
  "std 0.16 N·m, 500 Hz": {disturbance.std_nm: 0.16, joint_states.rate_hz: 500.0}
  "std 0.16 N·m, 600 Hz": {disturbance.std_nm: 0.16, joint_states.rate_hz: 600.0}
  "std 0.16 N·m, 700 Hz": {disturbance.std_nm: 0.16, joint_states.rate_hz: 700.0}
  "std 0.16 N·m, 800 Hz": {disturbance.std_nm: 0.16, joint_states.rate_hz: 800.0}
  "std 0.16 N·m, 900 Hz": {disturbance.std_nm: 0.16, joint_states.rate_hz: 900.0}
  "std 0.16 N·m, 1000 Hz": {disturbance.std_nm: 0.16, joint_states.rate_hz: 1000.0}
  "std 0.18 N·m, 100 Hz": {disturbance.std_nm: 0.18, joint_states.rate_hz: 100.0}
  "std 0.18 N·m, 200 Hz": {disturbance.std_nm: 0.18, joint_states.rate_hz: 200.0}
  "std 0.18 N·m, 300 Hz": {disturbance.std_nm: 0.18, joint_states.rate_hz: 300.0}
  "std 0.18 N·m, 400 Hz": {disturbance.std_nm: 0.18, joint_states.rate_hz: 400.0}
  "std 0.18 N·m, 500 Hz": {disturbance.std_nm: 0.18, joint_states.rate_hz: 500.0}
  "std 0.18 N·m, 600 Hz": {disturbance.std_nm: 0.18, joint_states.rate_hz: 600.0}
  "std 0.18 N·m, 700 Hz": {disturbance.std_nm: 0.18, joint_states.rate_hz: 700.0}
  "std 0.18 N·m, 800 Hz": {disturbance.std_nm: 0.18, joint_states.rate_hz: 800.0}
  "std 0.18 N·m, 900 Hz": {disturbance.std_nm: 0.18, joint_states.rate_hz: 900.0}
  "std 0.18 N·m, 1000 Hz": {disturbance.std_nm: 0.18, joint_states.rate_hz: 1000.0}
  "std 0.20 N·m, 100 Hz": {disturbance.std_nm: 0.2, joint_states.rate_hz: 100.0}
  "std 0.20 N·m, 200 Hz": {disturbance.std_nm: 0.2, joint_states.rate_hz: 200.0}
  "std 0.20 N·m, 300 Hz": {disturbance.std_nm: 0.2, joint_states.rate_hz: 300.0}
  "std 0.20 N·m, 400 Hz": {disturbance.std_nm: 0.2, joint_states.rate_hz: 400.0}
  "std 0.20 N·m, 500 Hz": {disturbance.std_nm: 0.2, joint_states.rate_hz: 500.0}
  "std 0.20 N·m, 600 Hz": {disturbance.std_nm: 0.2, joint_states.rate_hz: 600.0}
  "std 0.20 N·m, 700 Hz": {disturbance.std_nm: 0.2, joint_states.rate_hz: 700.0}
  "std 0.20 N·m, 800 Hz": {disturbance.std_nm: 0.2, joint_states.rate_hz: 800.0}
  "std 0.20 N·m, 900 Hz": {disturbance.std_nm: 0.2, joint_states.rate_hz: 900.0}
  "std 0.20 N·m, 1000 Hz": {disturbance.std_nm: 0.2, joint_states.rate_hz: 1000.0}
payloads: [5.0]
seeds: {start: 0, count: 100}
chunk_size: 50
metrics:
  - final_payload_error_kg
  - {kind: within_share, tol_kg: 0.5, from_s: 10}
  - tracking_rms_mm
