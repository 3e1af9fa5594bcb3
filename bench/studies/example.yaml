# A small study: 3 cases x 3 payloads x 6 seeds = 54 runs of 60 s (docs/studies.md).
#   evarobot study bench/studies/example.yaml --out /tmp/example-study
name: example
duration_s: 60
base:                                  # every run: overrides as with --set
  estimator.mode: robust
cases:                                 # name: overrides over the base ({} = none)
  "std 0.05 N·m (default)": {}
  "std 0.1 N·m": {disturbance.std_nm: 0.1}
  "2464 counts, 100 Hz": {encoder.counts_per_rev: 2464, joint_states.rate_hz: 100.0}
payloads: [0.0, 5.0, 10.0]             # payload.mass_kg of the runs
seeds: {start: 0, count: 6}            # disturbance.seed of the runs (or a list: [0, 1, 2])
chunk_size: 6                          # runs per Dask task
metrics:
  - final_payload_error_kg
  - {kind: max_payload_error_kg, from_s: 20}
  - {kind: within_share, tol_kg: 0.5, from_s: 10}
  - {kind: all_within, tol_kg: 0.5, from_s: 20}
  - tracking_rms_mm
