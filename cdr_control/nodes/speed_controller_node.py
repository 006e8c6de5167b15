"""
The ``speed_controller`` node: the surge-speed loop (ASMIBC, IBC, SMC or PID).

A thin wrapper over :func:`cdr_control.control.make_speed_controller`; the shared behaviour
(stepping on odometry, stale inputs, diagnostics, parameters) is described in
:mod:`cdr_control.nodes._controller`.

Inputs: ``odom`` (u = twist.linear.x) and ``setpoint/twist`` (u_d = linear.x).
Output: ``cmd/thrust`` (geometry_msgs/WrenchStamped, wrench.force.x = F_u [N], the other
components 0), stamped with the odometry's stamp.
Domain-dependent parameters: ``speed_bound`` (2.5 / 1.5 m/s) and ``max_thrust`` (25 / 15 N).
"""

import sys
from typing import Any, Dict

from cdr_control.control import make_speed_controller
from cdr_control.nodes import _controller, common
from cdr_control.nodes._runner import run_node
from geometry_msgs.msg import TwistStamped

NODE_NAME = 'speed_controller'

GAIN_TEXT = {
    'k_u1': 'proportional gain k_u1 on e_u [1/s]',
    'k_u3': 'adaptive sliding gain k_u3 [1/s]',
    'k_hu': 'largest expected |e_u| k_hu [m/s]',
    'gamma_u': 'adaptation rate gamma_u of eta_hat',
    'lam': 'proportional gain lambda [1/s]',
    'k_s': 'switching gain K_s [m/s^2]',
    'phi': 'boundary layer phi [m/s]',
    'k_p': 'proportional gain K_p [1/s]',
    'k_i': 'integral gain K_i [1/s^2]',
    'k_d': 'derivative gain K_d',
}


def parameter_specs():
    """Return the parameter table of the speed controller node."""
    return _controller.common_specs('m/s per s') + [
        common.positive('mass', 6.5, 'Mass m the controller assumes', unit='kg'),
        common.positive('speed_bound', 2.5, 'Speed bound u_bar (followed smoothly at run time)',
                        unit='m/s'),
        common.positive('max_thrust', 25.0, 'Actuator limit on F_u', unit='N'),
    ] + _controller.gain_specs('speed', GAIN_TEXT)


class SpeedControllerNode(_controller.ControllerNode):
    """
    The speed controller node.

    Parameters
    ----------
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``context``, ``parameter_overrides``).

    """

    BOUND = 'speed_bound'
    LIMIT = 'max_thrust'
    COMMAND_TOPIC = 'cmd/thrust'
    SETPOINTS = ('twist',)

    def __init__(self, **kwargs) -> None:
        self._sp_twist = (0.0, 0.0)
        super().__init__(NODE_NAME, parameter_specs(), **kwargs)

    def _make_controller(self, values: Dict[str, Any]):
        law = values['law']
        return make_speed_controller(law, mass=values['mass'], speed_bound=values['speed_bound'],
                                     max_thrust=values['max_thrust'],
                                     **_controller.gains_of(values, law))

    def _setpoint_subscriptions(self) -> None:
        self.create_subscription(TwistStamped, 'setpoint/twist',
                                 self._setpoint_callback('twist', common.parse_twist),
                                 common.STREAM_QOS,
                                 event_callbacks=common.hot_subscription_events())

    def _step(self, odom, dt: float) -> float:
        return self.controller.update(odom[3], self._sp_twist[0], dt)

    def _set_command(self, wrench, command: float) -> None:
        wrench.force.x = command

    def _setpoint_values(self) -> Dict[str, Any]:
        return {'setpoint_speed': self._sp_twist[0]}


def main(args=None) -> None:
    """Run the node until SIGINT or SIGTERM."""
    sys.exit(run_node(SpeedControllerNode, args=args))
