# Parameters of the mavlink_bridge node (ROS 2 params file). Doubles are written with a
# decimal point: the node refuses an integer for a double parameter.
#   ros2 run cdr_control mavlink_bridge --ros-args --params-file config/mavlink.yaml
# How to wire and configure the autopilot side: docs/mavlink.md.
mavlink_bridge:
  ros__parameters:
    # --- link ------------------------------------------------------------------------------
    # Loopback by default (sim in the loop with fake_flight_controller, or SITL). On the
    # robot: the Pixhack's TELEM2 on the Pi's UART, e.g. connection: /dev/ttyAMA0 with
    # baud: 921600 (SERIAL2_BAUD 921), or /dev/serial/by-id/usb-...-if00 over USB.
    connection: udpin:127.0.0.1:14550
    baud: 921600
    source_system: 255          # = MAV_GCS_SYSID on ArduPilot (RC override only from it)
    source_component: 191       # MAV_COMP_ID_ONBOARD_COMPUTER
    target_system: 1            # SYSID_THISMAV / MAV_SYS_ID; 0 = first autopilot heard
    target_component: 1
    autopilot: ardupilot        # ardupilot | px4 (the heartbeat overrides it once heard)
    heartbeat_timeout: 3.0      # s without a valid heartbeat -> link down, stop streaming
    reconnect_period: 1.0       # s between attempts to (re)open the link
    # --- commands --------------------------------------------------------------------------
    command_rate_hz: 50.0       # keep-alive stream of the override
    command_timeout: 0.25       # s: an older cmd/thrust or cmd/torque -> neutral, ERROR
    send_on_update: true        # send a fresh (F_u, T_r) pair at once
    output_mode: manual_control # manual_control | rc_override
    mixing: none                # none (autopilot mixes) | skid (left/right on RC channels)
    saturation: per_wheel       # per_wheel (as the drive) | axis
    max_thrust: 25.0            # N at full throttle: DriveLimits (M2006 rated, ground)
    max_torque: 12.5            # N m at full steering (water: 15.0 / 7.5)
    reverse_throttle: false
    reverse_steering: false
    throttle_channel: 3         # RCMAP_THROTTLE (rc_override, mixing none)
    steering_channel: 1         # RCMAP_ROLL
    left_channel: 1             # mixing skid: SERVO1_FUNCTION 51 (RCIN1)
    right_channel: 3            # mixing skid: SERVO3_FUNCTION 53 (RCIN3)
    pwm_min: 1100
    pwm_trim: 1500
    pwm_max: 1900
    # --- security --------------------------------------------------------------------------
    # A 32-byte key (64 hex digits) in a file readable by this user only:
    #   python3 -m cdr_control.mavlink.signing passphrase ~/.config/cdr_control/mavlink.key
    # and the same passphrase on the autopilot (MAVProxy: signing setup <passphrase>).
    signing_key_file: ''
    # --- telemetry -------------------------------------------------------------------------
    telemetry_rate_hz: 40.0     # ATTITUDE, LOCAL_POSITION_NED = the odom rate; Rover max 40
    imu_rate_hz: 10.0           # SCALED_IMU (ArduPilot) / HIGHRES_IMU (PX4)
    status_rate_hz: 2.0         # GLOBAL_POSITION_INT, SYS_STATUS
    position_source: auto       # auto | local | global
    position_timeout: 1.0
    frame_id: odom
    child_frame_id: base_link
    imu_frame_id: base_link
    # --- operator --------------------------------------------------------------------------
    mode: MANUAL                # requested on every (re)connection; '' = leave it alone
    ack_timeout: 1.0            # s per COMMAND_LONG attempt
    command_attempts: 3
    diagnostics_period: 1.0
