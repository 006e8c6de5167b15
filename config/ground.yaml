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
plant:
  ros__parameters:
    domain: ground
