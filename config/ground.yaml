# Ground-domain parameters (ROS 2 params file). Every domain-dependent value lives here.
guidance:
  ros__parameters:
    # Domain-dependent values only (laws, gains and look-ahead are the same in both domains,
    # as in the paper; their defaults are in the node). The terrain manager sets a section
    # with set_parameters_atomically: desired_speed < speed_bound is checked on the new set.
    desired_speed: 2.0      # u_d [m/s] (paper: 2 on the ground)
    speed_bound: 2.5        # u_bar [m/s], cross-check of desired_speed
    yaw_rate_bound: 2.5     # r_bar [rad/s], clips the psi_d rate (paper: 2.5 on the ground)
speed_controller:
  ros__parameters:
    domain: ground          # the domain of this section (start-up domain gate)
    domain_wait: 5.0        # [s] wait for terrain/mode at start (start-up domain gate)
    speed_bound: 2.5        # u_bar [m/s], followed smoothly (set_bound)
    max_thrust: 25.0        # F_u limit [N] (ground drive limits, cdr_control.mixing)
yaw_rate_controller:
  ros__parameters:
    domain: ground          # the domain of this section (start-up domain gate)
    domain_wait: 5.0        # [s] wait for terrain/mode at start (start-up domain gate)
    yaw_rate_bound: 2.5     # r_bar [rad/s], followed smoothly (set_bound)
    max_torque: 12.5        # T_r limit [N m] (ground drive limits)
terrain_manager:
  ros__parameters:
    # The robot's belief of where the water is (odom frame); the same map in both files.
    sources: [operator, geofence]
    combination: priority
    dwell_time: 1.0
    shore_margin: 0.5
    water_polygons: ['[[25.0, -20.0], [80.0, -20.0], [80.0, 40.0], [25.0, 40.0]]']
plant:
  ros__parameters:
    # The simulated truth: where the water is (the plant reads both files' model sections).
    water_polygons: ['[[25.0, -20.0], [80.0, -20.0], [80.0, 40.0], [25.0, 40.0]]']
    model:           # cdr_sim.dynamics.ModelParameters; k1, k2, k3 follow from the masses
      m1: 6.5
      m2: 6.5
      m3: 0.108
      X_u: 0.0
      X_uu: 0.0
      Y_v: 0.0
      Y_vv: 0.0
      N_r: 0.0
      N_rr: 0.0
      lateral_grip: 50.0
    drive:           # cdr_control.mixing.DriveLimits
      motor_torque: 1.0
      efficiency: 1.0
mavlink_bridge:
  ros__parameters:
    max_thrust: 25.0        # F_u mapped to full throttle [N] (the ground drive limit)
    max_torque: 12.5        # T_r mapped to full steering [N m] (the ground drive limit)
