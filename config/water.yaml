# Water-domain parameters (ROS 2 params file). Every domain-dependent value lives here.
guidance:
  ros__parameters:
    # Domain-dependent values only (laws, gains and look-ahead are the same in both domains,
    # as in the paper; their defaults are in the node). The terrain manager sets a section
    # with set_parameters_atomically: desired_speed < speed_bound is checked on the new set.
    desired_speed: 1.0      # u_d [m/s] (paper: 1 on the water)
    speed_bound: 1.5        # u_bar [m/s] (our choice: the paper gives none for the water)
    yaw_rate_bound: 1.5     # r_bar [rad/s] (paper: 1.5 on the water)
speed_controller:
  ros__parameters:
    domain: water           # the domain of this section (start-up domain gate)
    domain_wait: 5.0        # [s] wait for terrain/mode at start (start-up domain gate)
    speed_bound: 1.5        # u_bar [m/s], followed smoothly (set_bound)
    max_thrust: 15.0        # F_u limit [N] (water drive limits: paddle efficiency 0.6)
yaw_rate_controller:
  ros__parameters:
    domain: water           # the domain of this section (start-up domain gate)
    domain_wait: 5.0        # [s] wait for terrain/mode at start (start-up domain gate)
    yaw_rate_bound: 1.5     # r_bar [rad/s], followed smoothly (set_bound)
    max_torque: 7.5         # T_r limit [N m] (water drive limits)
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
      m1: 7.5
      m2: 8.636
      m3: 0.158
      X_u: 1.0
      X_uu: 2.75
      Y_v: 8.636
      Y_vv: 17.0
      N_r: 0.158
      N_rr: 0.326
      lateral_grip: 0.0
    drive:           # cdr_control.mixing.DriveLimits
      motor_torque: 1.0
      efficiency: 0.6
mavlink_bridge:
  ros__parameters:
    max_thrust: 15.0        # F_u mapped to full throttle [N] (the water drive limit)
    max_torque: 7.5        # T_r mapped to full steering [N m] (the water drive limit)
