"""
The full onboard control step in one object: waypoints + guidance + speed and yaw loops.

The ROS nodes run the same three pieces in separate processes (``guidance``,
``speed_controller``, ``yaw_rate_controller``); the batch tools (the paper reproduction, the
Monte Carlo study, the benchmark, a notebook) run them here, in one call per control step,
without ROS. Nothing is re-implemented: the pipeline holds a ``cdr_control.guidance`` law and
two ``cdr_control.control`` controllers and passes the values between them as the topics do::

    g = guidance.update(x, y, psi, u, v, dt)                       # setpoint/pose, /twist
    F_u = speed.update(u, g.desired_speed, dt)                     # cmd/thrust
    T_r = yaw.update(psi, r, g.desired_yaw, g.desired_yaw_rate, dt)  # cmd/torque

Domain changes (``set_domain``) do what the terrain manager does to the nodes: the desired
speed, the speed and yaw-rate bounds (followed smoothly by the controllers) and the actuator
limits of the new domain (``DomainSettings``; defaults: the paper's 2 m/s, 2.5 rad/s on the
ground and 1 m/s, 1.5 rad/s on water, speed bounds 2.5 and 1.5 m/s as in config/, the drive
limits of ``cdr_control.mixing``).

No rclpy, no numpy: plain floats in and out, about the cost of the three pieces.
"""

from dataclasses import asdict, dataclass
import math
from typing import Dict, Mapping, Optional, Sequence, Tuple

from cdr_control.control import make_speed_controller, make_yaw_controller
from cdr_control.guidance import make_guidance
from cdr_control.mixing import ground_drive_limits, water_drive_limits

DOMAINS = ('ground', 'water')
#: Nominal mass [kg] and yaw inertia [kg m^2] the controllers assume (paper, Table 1).
NOMINAL_MASS = 6.5
NOMINAL_INERTIA = 0.108


@dataclass(frozen=True)
class DomainSettings:
    """
    The domain-dependent values of the onboard step.

    Attributes
    ----------
    desired_speed : float
        u_d [m/s] (paper: 2 on the ground, 1 on water).
    speed_bound : float
        u_bar [m/s], the surge-speed bound of the speed loop.
    yaw_rate_bound : float
        r_bar [rad/s] (paper: 2.5 on the ground, 1.5 on water); also clips psi_d_dot.
    max_thrust : float
        Saturation of F_u [N] (the drive limit of the domain).
    max_torque : float
        Saturation of T_r [N m].

    """

    desired_speed: float
    speed_bound: float
    yaw_rate_bound: float
    max_thrust: float
    max_torque: float

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0.0 \
                    or (value == 0.0 and name != 'desired_speed'):
                raise ValueError(f'{name} must be a finite number > 0 (desired_speed >= 0), '
                                 f'got {value!r}')
            object.__setattr__(self, name, float(value))
        if self.desired_speed >= self.speed_bound:
            raise ValueError(f'desired_speed ({self.desired_speed}) must be below speed_bound '
                             f'({self.speed_bound})')

    def to_mapping(self) -> dict:
        """Return the fields as a plain mapping."""
        return asdict(self)


def default_domain_settings() -> Dict[str, DomainSettings]:
    """
    Return the ground and water settings of config/ground.yaml and config/water.yaml.

    The paper's desired speeds (2, 1 m/s) and yaw-rate bounds (2.5, 1.5 rad/s), the speed
    bounds of the config files (2.5 m/s ground, 1.5 m/s water: the paper gives none for the
    water) and the drive limits of each domain (``cdr_control.mixing``). The test suite
    checks that these equal the config files' values.
    """
    g = ground_drive_limits()
    w = water_drive_limits()
    return {
        'ground': DomainSettings(2.0, 2.5, 2.5, g.max_thrust, g.max_torque),
        'water': DomainSettings(1.0, 1.5, 1.5, w.max_thrust, w.max_torque),
    }


def domain_settings_from_params(params: Mapping) -> DomainSettings:
    """
    Return the settings of one domain from a ROS 2 params-file mapping.

    Parameters
    ----------
    params : mapping
        The loaded YAML of config/ground.yaml or config/water.yaml
        (``{node: {'ros__parameters': {...}}}``); the values are read from the
        ``guidance``, ``speed_controller`` and ``yaw_rate_controller`` sections.

    Returns
    -------
    DomainSettings
        The domain's settings.

    Raises
    ------
    ValueError
        If a value is missing or invalid.

    """
    def section(node):
        try:
            return params[node]['ros__parameters']
        except (KeyError, TypeError):
            raise ValueError(f'params file has no {node}: ros__parameters section') from None
    guidance = section('guidance')
    speed = section('speed_controller')
    yaw = section('yaw_rate_controller')
    try:
        return DomainSettings(guidance['desired_speed'], speed['speed_bound'],
                              yaw['yaw_rate_bound'], speed['max_thrust'], yaw['max_torque'])
    except KeyError as exc:
        raise ValueError(f'params file lacks {exc.args[0]!r}') from None


class OnboardPipeline:
    """
    One onboard control step: guidance law, speed controller, yaw controller.

    Parameters
    ----------
    guidance : cdr_control.guidance.GuidanceLaw
        The guidance law (owns the waypoint bookkeeping).
    speed_controller : object
        A ``make_speed_controller`` controller.
    yaw_controller : object
        A ``make_yaw_controller`` controller.
    settings : mapping, optional
        ``{'ground': DomainSettings, 'water': DomainSettings}`` (default:
        ``default_domain_settings()``).
    domain : str
        The starting domain; its settings are applied at once.

    Attributes
    ----------
    output : GuidanceOutput or None
        The guidance output of the last step (None before the first).
    thrust, torque : float
        The last commands (F_u [N], T_r [N m]).

    """

    __slots__ = ('guidance', 'speed_controller', 'yaw_controller', 'settings', 'domain',
                 'output', 'thrust', 'torque', 'steps')

    def __init__(self, guidance, speed_controller, yaw_controller,
                 settings: Optional[Mapping[str, DomainSettings]] = None,
                 domain: str = 'ground') -> None:
        self.guidance = guidance
        self.speed_controller = speed_controller
        self.yaw_controller = yaw_controller
        merged = default_domain_settings()
        if settings:
            for d, s in settings.items():
                if d not in DOMAINS:
                    raise ValueError(f'settings: unknown domain {d!r} (ground, water)')
                merged[d] = s if isinstance(s, DomainSettings) else DomainSettings(**s)
        self.settings = merged
        self.output = None
        self.thrust = 0.0
        self.torque = 0.0
        self.steps = 0
        self.domain = None
        self.set_domain(domain, immediate=True)

    @classmethod
    def build(cls, waypoints: Sequence, guidance: str = 'flos', speed_law: str = 'asmibc',
              yaw_law: str = 'asmibc', *, domain: str = 'ground',
              settings: Optional[Mapping[str, DomainSettings]] = None,
              lookahead: float = 2.0, acceptance_radius: float = 0.01, at_end: str = 'hold',
              guidance_params: Optional[Mapping] = None,
              speed_params: Optional[Mapping] = None, yaw_params: Optional[Mapping] = None,
              mass: float = NOMINAL_MASS, inertia: float = NOMINAL_INERTIA
              ) -> 'OnboardPipeline':
        """
        Build a pipeline from law names.

        Parameters
        ----------
        waypoints : sequence of (x, y)
            The mission (ENU, m).
        guidance : str
            ``'flos'``, ``'los'``, ``'alos'`` or ``'elos'``.
        speed_law : str
            A name of ``CONTROL_LAWS`` for the surge loop.
        yaw_law : str
            A name of ``CONTROL_LAWS`` for the yaw loop.
        domain : str
            Starting domain ('ground' or 'water').
        settings : mapping, optional
            Per-domain ``DomainSettings`` (default: ``default_domain_settings()``).
        lookahead : float
            Delta [m] (paper: 2).
        acceptance_radius : float
            R [m] (paper: 0.01).
        at_end : str
            ``'hold'``, ``'stop'`` or ``'loop'``.
        guidance_params : mapping, optional
            The law's own parameters (``gamma``, ``observer_gain``, ``exponent`` ...).
        speed_params : mapping, optional
            Gains of the speed controller.
        yaw_params : mapping, optional
            Gains of the yaw controller.
        mass : float
            The mass the speed loop assumes [kg].
        inertia : float
            The yaw inertia the yaw loop assumes [kg m^2].

        Returns
        -------
        OnboardPipeline
            Ready for ``step``.

        """
        merged = default_domain_settings()
        if settings:
            for d, s in settings.items():
                merged[d] = s if isinstance(s, DomainSettings) else DomainSettings(**s)
        if domain not in DOMAINS:
            raise ValueError(f"domain must be 'ground' or 'water', got {domain!r}")
        s = merged[domain]
        g = make_guidance(guidance, waypoints, lookahead=lookahead,
                          acceptance_radius=acceptance_radius, desired_speed=s.desired_speed,
                          yaw_rate_bound=s.yaw_rate_bound, at_end=at_end,
                          **dict(guidance_params or {}))
        sc = make_speed_controller(speed_law, mass=mass, speed_bound=s.speed_bound,
                                   max_thrust=s.max_thrust, **dict(speed_params or {}))
        yc = make_yaw_controller(yaw_law, inertia=inertia, yaw_rate_bound=s.yaw_rate_bound,
                                 max_torque=s.max_torque, **dict(yaw_params or {}))
        return cls(g, sc, yc, merged, domain)

    def set_domain(self, domain: str, immediate: bool = False) -> None:
        """
        Apply a domain's settings, as the terrain manager does to the nodes.

        Parameters
        ----------
        domain : str
            'ground' or 'water'.
        immediate : bool
            Jump the controllers' bounds at once (only before the first step); otherwise they
            follow the new bound smoothly (``set_bound``).

        """
        if domain not in DOMAINS:
            raise ValueError(f"domain must be 'ground' or 'water', got {domain!r}")
        if domain == self.domain:
            return
        s = self.settings[domain]
        self.guidance.desired_speed = s.desired_speed
        self.guidance.yaw_rate_bound = s.yaw_rate_bound
        self.speed_controller.set_bound(s.speed_bound, immediate=immediate)
        self.yaw_controller.set_bound(s.yaw_rate_bound, immediate=immediate)
        self.speed_controller.max_output = s.max_thrust
        self.yaw_controller.max_output = s.max_torque
        self.domain = domain

    def step(self, x: float, y: float, psi: float, u: float, v: float, r: float,
             dt: float) -> Tuple[float, float]:
        """
        Run one control step from an odometry sample; return (F_u [N], T_r [N m]).

        Parameters
        ----------
        x, y : float
            Position (ENU, m).
        psi : float
            Yaw (rad, ENU).
        u, v : float
            Over-ground body velocity (FLU, m/s), as odometry reports it.
        r : float
            Yaw rate (rad/s).
        dt : float
            Time since the previous step (s, > 0).

        Returns
        -------
        tuple of float
            The saturated surge force and yaw torque.

        Raises
        ------
        ValueError
            For a non-finite input or dt <= 0 (from the guidance law).

        """
        g = self.guidance.update(x, y, psi, u, v, dt)
        self.output = g
        thrust = self.speed_controller.update(u, g.desired_speed, dt)
        torque = self.yaw_controller.update(psi, r, g.desired_yaw, g.desired_yaw_rate, dt)
        self.thrust = thrust
        self.torque = torque
        self.steps += 1
        return thrust, torque

    def reset(self) -> None:
        """Reset the guidance law and both controllers to their initial states."""
        self.guidance.reset()
        self.speed_controller.reset()
        self.yaw_controller.reset()
        self.output = None
        self.thrust = 0.0
        self.torque = 0.0
        self.steps = 0

    def diagnostics(self) -> dict:
        """Return the last step's key values (built on call)."""
        g = self.output
        out = {'domain': self.domain, 'steps': self.steps, 'thrust': self.thrust,
               'torque': self.torque,
               'speed': self.speed_controller.diagnostics(),
               'yaw': self.yaw_controller.diagnostics()}
        if g is not None:
            out.update(cross_track_error=g.cross_track_error, desired_yaw=g.desired_yaw,
                       desired_speed=g.desired_speed, sideslip_estimate=g.sideslip_estimate,
                       segment_index=g.segment_index, done=g.done)
        return out


__all__ = ['DOMAINS', 'DomainSettings', 'NOMINAL_INERTIA', 'NOMINAL_MASS', 'OnboardPipeline',
           'default_domain_settings', 'domain_settings_from_params']
