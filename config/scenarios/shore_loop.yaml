# A mission of your own for scripts/sim.sh --scenario config/scenarios/shore_loop.yaml
# The keys are those of cdr_sim.scenarios.MissionScenario (to_mapping); `base:` starts from a
# built-in mission and only the keys given here change. Coordinates: odom frame, x east,
# y north [m]; angles [rad]; disturbances are accelerations [m/s^2, rad/s^2].
base: cross_domain
name: shore_loop
description: >
  A shorter round trip: 10 m on the ground, across the shore at x = 25 m, a 10 m leg on the
  water against a 0.3 m/s current to the north, and back to the start.
start: [10.0, 0.0, 0.0]            # x, y, yaw (u, v, r optional)
waypoints:
  - [10.0, 0.0]
  - [35.0, 0.0]
  - [35.0, 8.0]
  - [10.0, 8.0]
  - [10.0, 0.0]
duration: 80.0                     # time-out [s of sim time]
water:                             # the plant truth, and the terrain manager geofence
  - [[25.0, -20.0], [80.0, -20.0], [80.0, 40.0], [25.0, 40.0]]
drifts:
  - {kind: current, east: 0.0, north: 0.3, domains: [water]}
at_end: stop
seed: 7
