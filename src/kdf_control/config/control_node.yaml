# The parameters of the node kdf_control (ros2 run kdf_control control_node), with
# their defaults. Written by tools/node_config.py from the node's declarations:
# change those, then run it. Start the node with a copy holding your values:
#   ros2 run kdf_control control_node --ros-args --params-file my_control_node.yaml
kdf_control:
  ros__parameters:
    # Command source: off (e = 0), fixed (fixed.*) or lookup (the table)
    mode: "off"
    fixed:
      # Eccentricity in fixed mode (m); range 0 .. 1
      eccentricity: 0.0
      # Phase in fixed mode (rad); range -3.14159 .. 3.14159
      phase: 0.0
    # Sim time between commands (s); 0 = answer every engine_state; range 0 .. 10
    command_period: 0.0
    limits:
      # Travel of the eccentricity actuator (m): commands saturate here; range 1e-06 .. 1
      eccentricity_max: 0.003
      # Largest rate of the commanded eccentricity (m/s); range 1e-09 .. 100
      eccentricity_rate: 0.01
      # Largest rate of the commanded phase (rad/s); range 1e-09 .. 1000
      phase_rate: 2.0
    dead_band:
      # Changes of the target below this are not commanded (m); range 0 .. 0.01
      eccentricity: 2.0e-05
      # Changes of the target phase below this are not commanded (rad); range 0 .. 1
      phase: 0.005
    watchdog:
      # Sim time without a valid engine_state after which the command falls back to e = 0 (s);
      #   range 0.0001 .. 60
      timeout: 0.05
      # The same in wall time, for a sim or clock that stopped (s); range 0.01 .. 600
      wall_timeout: 1.0
      # Rate of the fall-back ramp to e = 0 (m/s); range 1e-09 .. 100
      fallback_rate: 0.02
    trim:
      # Inertia at the crankshaft of the trim's plant model (kg m^2); range 1e-06 .. 100
      inertia: 0.155
      # Fraction of the measured residual corrected per order estimate; range 1e-06 .. 1
      gain: 0.3
      # Authority of the trim on e (m); range 0 .. 0.1
      max_eccentricity: 0.0005
      # Authority of the trim on the phase (rad); range 0 .. 3.14159
      max_phase: 0.2
      # Adaptive trim around the table from the order tracks (mode lookup; needs a table file that
      #   records its design)
      enabled: false
      # The order track the trim works on; read-only: set at start
      signal: "joint_states/crankshaft/velocity"
    # Lookup table written by kdf table (YAML); read-only: set at start
    table_file: ""
    table:
      # Table speed axis (rpm), increasing; read-only: set at start
      speed_rpm: [0.0]
      # Table load axis (0..1), increasing; read-only: set at start
      load: [0.0]
      # Table eccentricity (m), row-major: one row per speed; read-only: set at start
      eccentricity: [0.0]
      # Table phase (rad), row-major: one row per speed; read-only: set at start
      phase: [0.0]
      # Table e_max (m); read-only: set at start
      eccentricity_max: 0.0
      # Period of equivalent phases (rad); read-only: set at start
      phase_period: 6.283185307179586
    speed:
      # Where the speed comes from: engine_state (kdf_msgs/EngineState), joint_state (the velocity
      #   of speed.joint in sensor_msgs/JointState on joint_states) or float64 (std_msgs/Float64 on
      #   speed, rad/s); read-only: set at start
      source: "engine_state"
      # The joint of joint_states whose velocity is the speed (speed.source joint_state); read-
      #   only: set at start
      joint: "crankshaft"
    load:
      # Where the load comes from: engine_state, or float64 (std_msgs/Float64 on load, 0..1); read-
      #   only: set at start
      source: "engine_state"
    commands:
      # Publish kdf's kdf_msgs/ActuatorCommand on actuator_command; read-only: set at start
      actuator_command: true
      # A ros2_control forward command controller: std_msgs/Float64MultiArray on
      #   <controller>/commands; empty = none; read-only: set at start
      controller: ""
      # The forward command controller's joints in its order (its joints parameter); read-only: set
      #   at start
      joints: ["kdf_eccentricity", "kdf_phase"]
      # The joint of commands.joints that sets the eccentricity (m); read-only: set at start
      eccentricity_joint: "kdf_eccentricity"
      # The joint of commands.joints that sets the phase (rad); read-only: set at start
      phase_joint: "kdf_phase"
