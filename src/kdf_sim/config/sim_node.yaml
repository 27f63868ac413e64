# The parameters of the node kdf_sim (ros2 run kdf_sim sim_node), with
# their defaults. Written by tools/node_config.py from the node's declarations:
# change those, then run it. Start the node with a copy holding your values:
#   ros2 run kdf_sim sim_node --ros-args --params-file my_sim_node.yaml
kdf_sim:
  ros__parameters:
    # Engine: i3_1l0_turbo, i4_2l0_turbo_diesel, mendes2008_6cyl or harmonic (torque.*); read-only:
    #   set at start
    engine: "i3_1l0_turbo"
    # Flywheel: smf, dmf, kdf, dmf_cpva; read-only: set at start
    device: "kdf"
    # KDF design (built-in, by engine name); empty = the engine's, else i3_1l0_turbo; read-only:
    #   set at start
    design: ""
    # Load: dyno (holds the profile speed) or vehicle (road load; profile load only); read-only:
    #   set at start
    load_side: "dyno"
    # YAML file whose run: section (profile, duration) replaces profile.* and duration; read-only:
    #   set at start
    scenario_file: ""
    # Rate of published samples (Hz of sim time); range 1 .. 100000; read-only: set at start
    publish_rate: 1000.0
    # Largest integrator step (s); each publish period is split into equal RK4 steps; range 1e-07
    #   .. 0.01; read-only: set at start
    step_size: 0.0002
    # Sim seconds per wall second; 0 = as fast as possible; range 0 .. 1000
    real_time_factor: 0.0
    # Sim time after which the node stops (s); 0 = run until stopped; range 0 .. 1e+06; read-only:
    #   set at start
    duration: 0.0
    # Rate of engine_state, actuator_state and /clock (Hz of sim time; a divisor of publish_rate);
    #   0 = publish_rate; range 0 .. 100000; read-only: set at start
    control_rate: 0.0
    # Rate of joint_states and drivetrain_torques (Hz of sim time; a divisor of publish_rate: every
    #   n-th sample, not filtered); 0 = publish_rate; range 0 .. 100000; read-only: set at start
    joint_states_rate: 0.0
    # Rate of sample_blocks (Hz of sim time: blocks of publish_rate / block_rate samples, rounded);
    #   0 = no blocks; range 0 .. 100000; read-only: set at start
    block_rate: 100.0
    # Period of the status on /diagnostics (s of sim time); range 0.001 .. 3600; read-only: set at
    #   start
    diagnostics_period: 1.0
    # Start once engine_state, and joint_states and sample_blocks together, have this many
    #   subscribers (and 0.5 s more: discovery runs both ways); 0 = at once; range 0 .. 100; read-
    #   only: set at start
    wait_subscribers: 0.0
    # Bandwidth of the dynamometer speed control (Hz); range 0.001 .. 100; read-only: set at start
    dyno_bandwidth: 1.0
    # Factor on the engine's gas torque: an engine unlike the model the table was made for; range 0
    #   .. 10; read-only: set at start
    engine_gain: 1.0
    torque:
      # Mean engine torque at full load (N m); range -100000 .. 100000; read-only: set at start
      mean: 170.0
      # Orders of the engine torque harmonics (1); read-only: set at start
      orders: [1.5, 3.0]
      # Amplitudes at full load (N m); read-only: set at start
      amplitudes: [350.0, 90.0]
      # Phases (rad): amplitude cos(order angle + phase); read-only: set at start
      phases: [0.0, 0.0]
    actuator:
      # End of travel of the eccentricity e (m); 0 = the design's e_max; range 0 .. 1; read-only:
      #   set at start
      eccentricity_max: 0.0
      # Largest rate of e (m/s); range 1e-09 .. 100; read-only: set at start
      eccentricity_rate_limit: 0.02
      # Largest rate of the phase beta (rad/s); range 1e-09 .. 1000; read-only: set at start
      phase_rate_limit: 3.0
      # Time constant of both actuators (s); range 1e-06 .. 100; read-only: set at start
      time_constant: 0.02
    profile:
      # Breakpoint times of the operating profile (s); read-only: set at start
      time: [0.0]
      # Engine speed at each breakpoint (rpm); read-only: set at start
      speed_rpm: [2000.0]
      # Engine load at each breakpoint (fraction of full load, 0..1); read-only: set at start
      load: [1.0]
    # Project file or built-in project: engine, crankshaft, KDF, actuators, driveline and load from
    #   it (then leave engine, design, load_side, dyno_bandwidth and actuator.* unset); empty =
    #   those parameters; read-only: set at start
    project: ""
