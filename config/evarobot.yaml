# Every parameter of evarobot_lowlevel with its default. The same file serves the ROS 2 nodes
# (--params-file) and the offline simulator (evarobot sim --params). SI units, names say them.
/**:
  ros__parameters:
    motor:
      torque_constant_nm_per_a: 0.018349  # K_t, Table I
      back_emf_constant_v_s_per_rad: 0.018344  # K_b = 1.921 mV/rpm, Table I
      rotor_inertia_kg_m2: 1.218271e-05  # J_m, Table I
      viscous_friction_nm_s_per_rad: 0.0001  # b_m, Table I
      resistance_ohm: 0.621532  # R_a, Table I
      inductance_h: 0.00072  # L_a, Table I
      gear_ratio: 14.0  # eta, motor turns per wheel turn
      supply_voltage_v: 12.0  # armature voltage is clamped to +-supply
      current_limit_a: 0.0  # driver current limit, 0 = none
    robot:
      wheel_separation_m: 0.3175  # L
      wheel_radius_m: 0.086  # r
      mass_kg: 13.402  # m_r
      inertia_kg_m2: 0.29172  # J_r about the robot CoM
      com_x_m: 0.0  # robot CoM x in the body frame
    payload:
      mass_kg: 0.0  # m_pl
      com_x_m: -0.05  # payload CoM x in the body frame (negative = behind P)
      inertia_kg_m2: 0.0  # payload inertia about its own CoM (0 = point mass)
      changes: ""  # schedule "T:KG,T:KG,...": at plant time T s the payload becomes KG kg
    disturbance:
      std_nm: 0.05  # standard deviation of each held sample, 0 = off
      noise_power_nm2_s: 0.0  # Simulink noise power; > 0 overrides std_nm
      sample_time_s: 0.01  # each sample is held this long
      seed: 0  # random seed; the wheels get independent streams
    encoder:
      counts_per_rev: 0  # counts per wheel revolution (motor edges x gear), 0 = ideal; Evarobot: 44 CPR x 4 x 14 = 2464
      quadrature: true  # counts are quadrature edges: counts_per_rev must be a multiple of 4
      velocity_method: mt  # driver speed from counts: mt = edge timing (M/T), difference = count difference over one control period
      edge_timer_resolution_s: 1.0e-06  # mt: resolution of the edge capture timer, 0 = exact
    joint_states:
      rate_hz: 1000.0  # publish rate (20..1000); the estimator is fed at this rate, the PI stays at sim.control_period_s
      stamp_jitter_s: 0.0  # std of the stamps around the sample times (Gaussian, seeded by disturbance.seed)
      effort: true  # true: effort = the model's eta K_t x the measured current (plant.current_sensor); false: left empty (torque from wheel_voltage and the motor model)
    controller:
      kp_right_v_s_per_rad: 14.7  # K_P right, eq. (28a)
      ki_right_v_per_rad: 70.25  # K_I right, eq. (28a)
      kp_left_v_s_per_rad: 14.7  # K_P left, eq. (28b)
      ki_left_v_per_rad: 70.25  # K_I left, eq. (28b)
      anti_windup: back_calculation  # integrator protection at the supply limit
      tracking_time_s: 0.0  # back-calculation time constant, 0 = K_P/K_I
      feedforward: none  # model feedforward added to the PI: none = PI alone, nominal = robot without payload, adaptive = estimated m, J_t, d
      feedforward_payload_std_kg: 10.0  # adaptive: spread of the payload around 0 kg that an estimate is weighed against
      feedforward_inertia_std_kg_m2: 0.3  # adaptive: spread of J_t around the nominal
      feedforward_d_std_m: 0.1  # adaptive: spread of d around the nominal
      feedforward_max_payload_kg: 20.0  # adaptive: largest payload used
      feedforward_max_inertia_kg_m2: 2.0  # adaptive: largest J_t used
      feedforward_max_d_m: 0.2  # adaptive: largest |d| used
      feedforward_payload_rate_kg_per_s: 5.0  # adaptive: fastest change of the payload used
      feedforward_inertia_rate_kg_m2_per_s: 0.3  # adaptive: fastest change of J_t used
      feedforward_d_rate_m_per_s: 0.2  # adaptive: fastest change of d used
      feedforward_spread_time_s: 10.0  # adaptive: window over which an estimate's own wandering is measured and distrusted, 0 = off
      feedforward_min_excitation: 0.001  # adaptive: nominal model while the robust estimator's excitation figure (data weight over the prior's) is below this
      feedforward_min_excitation_paper: 1.0  # adaptive: nominal model while the paper estimator's excitation figure (rho_0 over mean diag P) is below this
      feedforward_change_hold_s: 0.5  # adaptive: nominal model for this long after a detected payload change
      feedforward_doubt_gain: 0.5  # adaptive: share of the (nominal) feedforward kept while the model is in doubt (no std yet, low excitation, change in progress); 0 = PI alone
      feedforward_gain_rate_per_s: 0.1  # adaptive: fastest change of that share (1/s)
    limits:
      linear_has_velocity_limits: true  # clamp v
      linear_max_velocity_mps: 2.0  # v upper limit
      linear_min_velocity_mps: -2.0  # v lower limit
      linear_has_acceleration_limits: true  # rate-limit v
      linear_max_acceleration_mps2: 2.0  # dv/dt upper limit
      linear_min_acceleration_mps2: -2.0  # dv/dt lower limit (deceleration)
      angular_has_velocity_limits: true  # clamp w
      angular_max_velocity_radps: 3.0  # w upper limit
      angular_min_velocity_radps: -3.0  # w lower limit
      angular_has_acceleration_limits: true  # rate-limit w
      angular_max_acceleration_radps2: 6.0  # dw/dt upper limit
      angular_min_acceleration_radps2: -6.0  # dw/dt lower limit
    trajectory:
      kind: eight  # reference shape
      x0_m: 1.0  # start x (paper: 1 m)
      y0_m: 1.0  # start y (paper: 1 m)
      amplitude_m: 6.0  # eight: A (docs/model.md: 6 m)
      period_s: 60.0  # eight: T (docs/model.md: 60 s)
      radius_m: 3.0  # circle: radius
      speed_mps: 1.0  # circle and line: speed
      heading_rad: 0.0  # circle and line: initial heading
      time_scaling: auto  # auto = slow the reference down in time until the limits and the motors allow it; off = keep it and warn
      limit_margin: 0.95  # share of each velocity and acceleration limit the reference may use
      voltage_margin: 0.8  # share of the supply voltage the reference may need; the rest is left for the PI
    estimator:
      mode: robust  # paper = RLS of eq. (20)-(26); robust = instrumental variables
      forgetting_factor: 0.999  # paper mode: gamma per sample (Sec. V)
      initial_covariance: 1.0  # paper mode: rho_0 in P(0) = rho_0 I
      block_s: 0.02  # robust mode: equations are summed over blocks this long
      memory_s: 120.0  # robust mode: forgetting time constant
      prior_blocks: 1.0  # robust mode: weight of the nominal-robot prior, in blocks
      early_prior_blocks: 50.0  # robust mode: extra weight of the nominal robot's J_eff and yaw friction at the start, in blocks; fades over early_prior_s
      early_prior_s: 10.0  # robust mode: time constant over which the early prior's extra weight fades
      change_threshold: 10.0  # robust mode: chi-square of the score test (held 0.2 s), 0 = off
      change_window_s: 3.0  # robust mode: window of the change test
      change_discount: 0.0  # robust mode: weight kept of old data after a change
      change_accept: 13.0  # robust mode: Wald chi-square(6) over which the candidate (new payload) is the output
      change_accept_s: 0.2  # robust mode: the Wald statistic must stay over it this long
      change_commit: 60.0  # robust mode: Wald statistic that makes the candidate replace the old estimate at once
      change_commit_s: 1.0  # robust mode: the candidate also replaces the old estimate once it has been the output this long
      change_seed_s: 1.0  # robust mode: a candidate starts from the data of about this long before its alarm
      change_seed_fade_s: 2.0  # robust mode: a candidate's seed fades out of its data, and after a change out of the estimate's, with this time constant (s); 0 = kept
      change_relocate_s: 6.0  # robust mode: a change alarm looks this far back for the most likely change time and starts its candidate from the data since then (at most 6 s at 20 ms blocks); 0 = from the seed (change_seed_s)
      change_candidate_s: 15.0  # robust mode: life of a candidate; replaces the old estimate then if it is the output
      change_carry: true  # robust mode: a candidate and the estimate after a change keep the old segment's payload-independent friction ratios c_v/c_m, c_w/c_t (GMM form); sooner after a change and less overshoot (README); false = from the data since the change alone
      change_carry_cd_std_m: 0.02  # robust mode: with change_carry, also keep the old c_d with this much drift allowed (m), 0 = not kept
      drift_memory_s: 7.0  # robust mode: the drift check compares the estimate with the data of about this long (a change too small for the alarm widens the interval); 0 = off
      drift_threshold: 1.2  # robust mode: Wald statistic of that comparison (one equation's chi-square(3)) W below which the interval is not widened; share 1 - this/W
      drift_alarm: 12.0  # robust mode: z^2 of c_m, the last 8-9 s against the estimate before them, over which, held drift_alarm_s, a candidate starts from their data (a change too small for the change test); 0 = off
      drift_alarm_s: 0.5  # robust mode: the drift alarm needs z^2 over drift_alarm this long
      drift_accept: 12.0  # robust mode: a drift alarm's candidate is the output while its z^2 of c_m against the estimate before the window stays over this (held drift_accept_s)
      drift_accept_s: 1.0  # robust mode: a drift alarm's candidate must stay over drift_accept this long before it is the output (a rough floor's brief window excursions are not changes)
      drift_commit_s: 1.0  # robust mode: a drift alarm's candidate replaces the old estimate once it has been the output this long
      drift_max_std_kg: 0.45  # robust mode: a drift alarm's candidate is used only while its payload std is at most this (a window too noisy to resolve a small change); 0 = no limit
      stamp_filter_s: 1.0  # sample times from the joint_states stamps by a clock tracker with this time constant (jittered stamps); 0 = the stamps as they are
      publish_rate_hz: 50.0  # estimate topics rate (node and bags)
    sim:
      control_period_s: 0.001  # controller and plant period (paper: 1 ms)
      duration_s: 60.0  # length of the run (paper: 60 s)
    plant:  # the simulated robot apart from the model (docs/plant_mismatch.md); only the plant reads these
      motor:
        resistance_ohm: -1.0  # R_a of both plant motors (hot motor: higher); -1 = the model's
        inductance_h: -1.0  # L_a of both plant motors; -1 = the model's
        torque_constant_nm_per_a: -1.0  # K_t of both plant motors; -1 = the model's
        back_emf_constant_v_s_per_rad: -1.0  # K_b of both plant motors; -1 = the model's
        rotor_inertia_kg_m2: -1.0  # J_m of both plant motors; -1 = the model's
        viscous_friction_nm_s_per_rad: -1.0  # b_m at the motor shaft of both plant motors; -1 = the model's
        coulomb_friction_nm: 0.0  # constant friction torque at the motor shaft (the model has none; wheel side: eta times it, smoothed within 0.1 rad/s of standstill)
        gear_efficiency: 1.0  # gearbox efficiency: the wheel gets efficiency x eta x K_t x i (the model: 1)
      left:
        wheel_radius_m: -1.0  # effective radius of this wheel (worn or compressed tyre); -1 = plant.robot's, then the model's
        resistance_ohm: -1.0  # R_a of this wheel's motor; -1 = plant.motor's, then the model's
        inductance_h: -1.0  # L_a of this wheel's motor; -1 = plant.motor's, then the model's
        torque_constant_nm_per_a: -1.0  # K_t of this wheel's motor; -1 = plant.motor's, then the model's
        back_emf_constant_v_s_per_rad: -1.0  # K_b of this wheel's motor; -1 = plant.motor's, then the model's
        rotor_inertia_kg_m2: -1.0  # J_m of this wheel's motor; -1 = plant.motor's, then the model's
        viscous_friction_nm_s_per_rad: -1.0  # b_m at this motor's shaft; -1 = plant.motor's, then the model's
        coulomb_friction_nm: -1.0  # Coulomb friction at this motor's shaft; -1 = plant.motor's, then the model's
        gear_efficiency: -1.0  # efficiency of this wheel's gearbox; -1 = plant.motor's, then the model's
      right:
        wheel_radius_m: -1.0  # effective radius of this wheel (worn or compressed tyre); -1 = plant.robot's, then the model's
        resistance_ohm: -1.0  # R_a of this wheel's motor; -1 = plant.motor's, then the model's
        inductance_h: -1.0  # L_a of this wheel's motor; -1 = plant.motor's, then the model's
        torque_constant_nm_per_a: -1.0  # K_t of this wheel's motor; -1 = plant.motor's, then the model's
        back_emf_constant_v_s_per_rad: -1.0  # K_b of this wheel's motor; -1 = plant.motor's, then the model's
        rotor_inertia_kg_m2: -1.0  # J_m of this wheel's motor; -1 = plant.motor's, then the model's
        viscous_friction_nm_s_per_rad: -1.0  # b_m at this motor's shaft; -1 = plant.motor's, then the model's
        coulomb_friction_nm: -1.0  # Coulomb friction at this motor's shaft; -1 = plant.motor's, then the model's
        gear_efficiency: -1.0  # efficiency of this wheel's gearbox; -1 = plant.motor's, then the model's
      robot:
        wheel_separation_m: -1.0  # effective wheel separation of the plant; -1 = the model's
        wheel_radius_m: -1.0  # effective radius of both plant wheels (a wheel's own wins); -1 = the model's
      thermal:
        time_constant_s: 0.0  # tau of the winding temperature, 0 = off (R stays R_a)
        thermal_resistance_k_per_w: 5.0  # R_th: steady temperature rise per watt of i^2 R
        temperature_coefficient_per_k: 0.0039  # alpha of the winding (copper: 0.0039)
        initial_rise_k: 0.0  # temperature rise over ambient at the start (R_a is at ambient)
      current_sensor:
        noise_std_a: 0.0  # white noise of each current sample (seeded by disturbance.seed)
        offset_a: 0.0  # constant offset of both current readings

# Node-local parameters (declared by the node itself; set them with `ros2 run ... --ros-args -p NAME:=VALUE`):
#   recorder:   chunk_s 0.25 (an MCAP chunk closes at least this often in plant and in wall time: the most a
#               SIGKILL loses), max_bag_duration_s 0 and max_bag_size_bytes 0 (0: one storage file, as
#               `ros2 bag record`), queue_depth 0 (0: keep all, reliable: a burst is never dropped)
#   controller, estimator: guard.ignore_suspect_joint_states true (ignore joint_states while a second node
#               publishes them, or whose stamp does not increase; a diagnostics ERROR either way),
#               guard.watch_period_s 0.1 (how often the publishers are looked at)
