"""
The ``yaw_rate_controller`` node: yaw-angle outer loop and yaw-rate inner loop.

A thin wrapper over :func:`cdr_control.control.make_yaw_controller` (ASMIBC, IBC, SMC or
PID); the shared behaviour (stepping on odometry, stale inputs, diagnostics, parameters) is
described in :mod:`cdr_control.nodes._controller`.

Inputs: ``odom`` (psi from the orientation, r = twist.angular.z), ``setpoint/pose``
(psi_d = the orientation's yaw) and ``setpoint/twist`` (psi_d rate = angular.z); both
setpoints must be fresh.
Output: ``cmd/torque`` (geometry_msgs/WrenchStamped, wrench.torque.z = T_r [N m], FLU:
positive turns left), stamped with the odometry's stamp.
Domain-dependent parameters: ``yaw_rate_bound`` (2.5 / 1.5 rad/s) and ``max_torque``
(12.5 / 7.5 N m).
"""

import sys
from typing import Any, Dict

from cdr_control.control import make_yaw_controller
from cdr_control.nodes import _controller, common
from cdr_control.nodes._runner import run_node
from geometry_msgs.msg import PoseStamped, TwistStamped

NODE_NAME = 'yaw_rate_controller'

GAIN_TEXT = {
    'k_psi': 'yaw-angle gain k_psi (r_d = -k_psi e_psi + psi_d rate) [1/s]',
    'k_r1': 'yaw-rate gain k_r1 [1/s]',
    'k_r3': 'adaptive sliding gain k_r3 [1/s]',
    'k_hr': 'largest expected |e_r| k_hr [rad/s]',
    'gamma_r': 'adaptation rate gamma_r of eta_hat',
    'c': 'sliding-surface slope c [1/s]',
    'lam': 'reaching gain lambda [1/s]',
    'k_s': 'switching gain K_s [rad/s^2]',
    'phi': 'boundary layer phi [rad/s]',
    'k_p': 'proportional gain K_p [1/s^2]',
    'k_i': 'integral gain K_i [1/s^3]',
    'k_d': 'derivative gain K_d [1/s]',
}


def parameter_specs():
    """Return the parameter table of the yaw-rate controller node."""
    return _controller.common_specs('rad/s per s') + [
        common.positive('inertia', 0.108, 'Yaw inertia I the controller assumes',
                        unit='kg m^2'),
        common.positive('yaw_rate_bound', 2.5, 'Yaw-rate bound r_bar (followed smoothly at '
                        'run time)', unit='rad/s'),
        common.positive('max_torque', 12.5, 'Actuator limit on T_r', unit='N m'),
    ] + _controller.gain_specs('yaw', GAIN_TEXT)


class YawRateControllerNode(_controller.ControllerNode):
    """
    The yaw-rate controller node.

    Parameters
    ----------
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``context``, ``parameter_overrides``).

    """

    BOUND = 'yaw_rate_bound'
    LIMIT = 'max_torque'
    COMMAND_TOPIC = 'cmd/torque'
    SETPOINTS = ('pose', 'twist')

    def __init__(self, **kwargs) -> None:
        self._sp_pose = (0.0, 0.0, 0.0)
        self._sp_twist = (0.0, 0.0)
        super().__init__(NODE_NAME, parameter_specs(), **kwargs)

    def _make_controller(self, values: Dict[str, Any]):
        law = values['law']
        return make_yaw_controller(law, inertia=values['inertia'],
                                   yaw_rate_bound=values['yaw_rate_bound'],
                                   max_torque=values['max_torque'],
                                   **_controller.gains_of(values, law))

    def _setpoint_subscriptions(self) -> None:
        self.create_subscription(PoseStamped, 'setpoint/pose',
                                 self._setpoint_callback('pose', common.parse_pose_yaw),
                                 common.STREAM_QOS,
                                 event_callbacks=common.hot_subscription_events())
        self.create_subscription(TwistStamped, 'setpoint/twist',
                                 self._setpoint_callback('twist', common.parse_twist),
                                 common.STREAM_QOS,
                                 event_callbacks=common.hot_subscription_events())

    def _step(self, odom, dt: float) -> float:
        return self.controller.update(odom[2], odom[5], self._sp_pose[2], self._sp_twist[1], dt)

    def _set_command(self, wrench, command: float) -> None:
        wrench.torque.z = command

    def _setpoint_values(self) -> Dict[str, Any]:
        return {'setpoint_yaw': self._sp_pose[2], 'setpoint_yaw_rate': self._sp_twist[1]}


def main(args=None) -> None:
    """Run the node until SIGINT or SIGTERM."""
    sys.exit(run_node(YawRateControllerNode, args=args))
