# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Telemetry in: MAVLink NED/FRD -> REP-103 ENU/FLU odometry and IMU (real pymavlink messages)."""

import math

from cdr_control.geometry import quaternion_to_rpy
from cdr_control.mavlink import load_mavutil
from cdr_control.mavlink.telemetry import (attitude_from_mavlink, enu_to_geodetic,
                                           geodetic_to_enu, GRAVITY, TelemetryState,
                                           world_to_body)
import numpy as np
import pytest

mavlink = load_mavutil().mavlink
MAV = mavlink.MAVLink(None)

YAW_ENU = 0.3                       # a little north of east
HEADING_NED = math.pi / 2 - YAW_ENU  # clockwise from north


def attitude(roll=0.0, pitch=0.0, yaw=HEADING_NED, p=0.0, q=0.0, r=0.0, ms=1000):
    return MAV.attitude_encode(ms, roll, pitch, yaw, p, q, r)


def local(north, east, down, vn, ve, vd):
    return MAV.local_position_ned_encode(0, north, east, down, vn, ve, vd)


def test_known_heading_position_and_body_velocity():
    tel = TelemetryState()
    # Forward at 2 m/s and 0.5 m/s to the robot's left, heading YAW_ENU in ENU.
    c, s = math.cos(YAW_ENU), math.sin(YAW_ENU)
    v_east = 2.0 * c - 0.5 * s
    v_north = 2.0 * s + 0.5 * c
    tel.on_local_position(local(4.0, 3.0, 1.0, v_north, v_east, 0.0), now=10.0)
    odom, imu = tel.on_attitude(attitude(r=-0.4), now=10.01)   # FRD yawspeed -0.4: CCW
    assert odom is not None and imu is not None
    np.testing.assert_allclose(odom.position, (3.0, 4.0, -1.0))
    assert odom.yaw == pytest.approx(YAW_ENU)
    np.testing.assert_allclose(quaternion_to_rpy(*odom.attitude.quaternion), (0.0, 0.0, YAW_ENU),
                               atol=1e-12)
    np.testing.assert_allclose(odom.linear_velocity, (2.0, 0.5, 0.0), atol=1e-12)
    np.testing.assert_allclose(odom.attitude.angular_velocity, (0.0, 0.0, 0.4), atol=1e-12)
    assert odom.source == 'local'


@pytest.mark.parametrize('heading_deg, yaw_enu', [(0.0, math.pi / 2), (90.0, 0.0),
                                                  (180.0, -math.pi / 2), (270.0, -math.pi),
                                                  (-45.0, 3 * math.pi / 4)])
def test_compass_headings(heading_deg, yaw_enu):
    att = attitude_from_mavlink(0.0, 0.0, math.radians(heading_deg), 0.0, 0.0, 0.0)
    assert att.yaw == pytest.approx(yaw_enu)
    assert -math.pi <= att.yaw < math.pi


def test_roll_and_pitch_signs_and_the_full_rotation():
    # FRD roll 0.1 (right side down) stays 0.1 in FLU; FRD pitch 0.2 (nose up) is -0.2.
    tel = TelemetryState()
    pitch = 0.2
    c, s = math.cos(YAW_ENU), math.sin(YAW_ENU)
    # Driving 2 m/s along the (pitched-up) nose: the velocity climbs.
    v_h = 2.0 * math.cos(pitch)
    tel.on_local_position(local(0.0, 0.0, 0.0, v_h * s, v_h * c, -2.0 * math.sin(pitch)), 0.0)
    odom, _ = tel.on_attitude(attitude(roll=0.1, pitch=pitch, p=0.05, q=0.07), 0.0)
    rpy = quaternion_to_rpy(*odom.attitude.quaternion)
    np.testing.assert_allclose(rpy, (0.1, -0.2, YAW_ENU), atol=1e-12)
    np.testing.assert_allclose(odom.attitude.angular_velocity, (0.05, -0.07, -0.0), atol=1e-12)
    # The roll does not change a velocity along the body x axis.
    np.testing.assert_allclose(odom.linear_velocity, (2.0, 0.0, 0.0), atol=1e-12)


def test_world_to_body_is_a_rotation():
    rng = np.random.default_rng(7)
    for _ in range(50):
        r, p, y = rng.uniform(-1.0, 1.0, 3)
        v = rng.normal(size=3)
        b = world_to_body(tuple(v), r, p, y)
        assert np.linalg.norm(b) == pytest.approx(np.linalg.norm(v))
    np.testing.assert_allclose(world_to_body((0.0, 1.0, 0.0), 0.0, 0.0, math.pi / 2),
                               (1.0, 0.0, 0.0), atol=1e-12)


def test_no_odometry_without_a_fresh_position():
    tel = TelemetryState(position_timeout=0.5)
    odom, imu = tel.on_attitude(attitude(), now=0.0)
    assert odom is None and imu is not None      # IMU only: orientation is known
    tel.on_local_position(local(1.0, 2.0, 0.0, 0.0, 0.0, 0.0), now=1.0)
    assert tel.on_attitude(attitude(), now=1.4)[0] is not None
    assert tel.on_attitude(attitude(), now=1.6)[0] is None   # position stale


def test_global_position_relative_to_the_first_fix_and_auto_fallback():
    tel = TelemetryState(position_source='auto', position_timeout=1.0)
    lat0, lon0, alt0 = 22.5, 114.0, 10.0
    tel.on_global_position(MAV.global_position_int_encode(
        0, int(lat0 * 1e7), int(lon0 * 1e7), int(alt0 * 1000), 0, 0, 0, 0, 9000), now=0.0)
    lat, lon, alt = enu_to_geodetic(5.0, 10.0, 0.0, lat0, lon0, alt0)
    # 1 m/s north, 2 m/s east (cm/s, NED).
    tel.on_global_position(MAV.global_position_int_encode(
        0, int(round(lat * 1e7)), int(round(lon * 1e7)), int(alt * 1000), 0, 100, 200, 0,
        9000), now=0.1)
    odom, _ = tel.on_attitude(attitude(yaw=math.pi / 2), now=0.2)   # facing east
    assert odom.source == 'global'
    np.testing.assert_allclose(odom.position[:2], (5.0, 10.0), atol=0.02)   # 1e-7 deg ~ 1 cm
    np.testing.assert_allclose(odom.linear_velocity, (2.0, 1.0, 0.0), atol=1e-9)
    # A fresh local position wins in 'auto'.
    tel.on_local_position(local(7.0, 8.0, 0.0, 0.0, 0.0, 0.0), now=0.3)
    assert tel.on_attitude(attitude(), now=0.35)[0].source == 'local'


def test_geodetic_round_trip():
    for east, north in ((0.0, 0.0), (120.0, -40.0), (-3000.0, 2500.0)):
        lat, lon, alt = enu_to_geodetic(east, north, 1.5, 47.0, 8.0, 400.0)
        np.testing.assert_allclose(geodetic_to_enu(lat, lon, alt, 47.0, 8.0, 400.0),
                                   (east, north, 1.5), atol=1e-6)


def test_imu_at_rest_reads_plus_g_up_and_rates_in_flu():
    tel = TelemetryState()
    tel.on_scaled_imu(MAV.scaled_imu_encode(0, 100, 50, -1000, 0, 0, 0, 0, 0, 0), now=0.0)
    _, imu = tel.on_attitude(attitude(r=0.3), now=0.01)
    np.testing.assert_allclose(imu.linear_acceleration,
                               (0.1 * GRAVITY, -0.05 * GRAVITY, GRAVITY), atol=1e-9)
    assert imu.attitude.angular_velocity[2] == pytest.approx(-0.3)
    tel.on_highres_imu(MAV.highres_imu_encode(0, 0.0, 0.0, -9.81, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                                              0, 0), now=0.02)
    _, imu = tel.on_attitude(attitude(), now=0.03)
    assert imu.linear_acceleration[2] == pytest.approx(9.81)


def test_non_finite_telemetry_is_rejected():
    tel = TelemetryState()
    tel.on_local_position(local(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), now=0.0)
    odom, imu = tel.on_attitude(attitude(yaw=math.nan), now=0.0)
    assert odom is None and imu is None
    tel.on_local_position(local(math.nan, 0.0, 0.0, 0.0, 0.0, 0.0), now=0.1)
    assert tel.rejected == 2
    odom, _ = tel.on_attitude(attitude(), now=0.2)
    assert odom.position == (0.0, 0.0, -0.0)     # the last good position


def test_battery_from_sys_status():
    tel = TelemetryState()
    tel.on_sys_status(MAV.sys_status_encode(0, 0, 0, 0, 12400, 250, 87, 0, 0, 0, 0, 0, 0))
    assert (tel.battery.voltage, tel.battery.current, tel.battery.remaining) == \
        pytest.approx((12.4, 2.5, 0.87))
    tel.on_sys_status(MAV.sys_status_encode(0, 0, 0, 0, 65535, -1, -1, 0, 0, 0, 0, 0, 0))
    assert all(math.isnan(v) for v in (tel.battery.voltage, tel.battery.current,
                                       tel.battery.remaining))
