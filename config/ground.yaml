# Ground-domain parameters (ROS 2 params file). Every domain-dependent value lives here.
guidance:
  ros__parameters:
    desired_speed: 2.0
speed_controller:
  ros__parameters:
    desired_speed: 2.0
yaw_rate_controller:
  ros__parameters:
    yaw_rate_bound: 2.5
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
