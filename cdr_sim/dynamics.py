"""
The unified 3-DOF model of the cross-domain robot (paper formula 12), RK4, and the ``Plant``.

State (x, y, psi, u, v, r): ENU position [m], yaw [rad] (CCW from east), body FLU surge and
sway velocity [m/s] and yaw rate [rad/s]. Kinematics (formula 1, R = Rz(psi)) and dynamics
(formula 12 as restated in math.md section 2, damping as positive magnitudes):

    x'   = u_g cos psi - v_g sin psi + c_E          u_g = u + d_u,  v_g = v + d_v (body drift)
    y'   = u_g sin psi + v_g cos psi + c_N          (c_E, c_N): water current (earth frame)
    psi' = r
    u'   = k1 v r - (X_u + X_uu |u|) u / m1 + F_u / m1 + a_u
    v'   = k2 u r - (Y_v + Y_vv |v|) v / m2 - g_lat v  + a_v
    r'   = k3 u v - (N_r + N_rr |r|) r / m3 + T_r / m3 + a_r

a_u, a_v, a_r are the disturbance accelerations (``cdr_sim.disturbances``; the paper's
d_i / m_i). (u, v, r) is the velocity relative to the water (on the ground: relative to the
ground). A current enters kinematically: with an irrotational, constant current Fossen's
equations in the relative velocity nu_r are exactly the ones above (Fossen, Handbook of Marine
Craft Hydrodynamics and Motion Control, 2011, section 10.3), so damping, added mass and Munk
moment act on nu_r while the position moves with nu_r + current. A body drift (Case 1's
lateral velocity, a skid or wind) is likewise a velocity added kinematically. ``odometry()``
returns the over-ground velocity in the body frame, what a GPS/visual odometry would see.

Ground (math.md section 2): m1 = m2 = m = 6.5 kg, m3 = I = 0.108 kg m^2, k1 = 1, k2 = -1,
k3 = 0, no water force. **[choice] lateral grip** g_lat = 50 1/s: a wheeled robot's tyres
do not let it slide sideways like the frictionless puck that v' = -u r would be. With it the
steady side-slip velocity in a turn is v = -u r / g_lat (2 m/s, 0.5 rad/s: v = -0.02 m/s,
0.6 degrees of side-slip); the time constant 20 ms is well resolved by RK4 at 1 ms
(h g_lat = 0.05, far inside RK4's stability limit of 2.78).

Water. **[choice]** The paper gives the form, not the numbers. For a 6.5 kg, 85 x 55 cm hull
that floats with its wheel-paddles partly immersed (effective immersed depth T = 4 cm, length
L = 0.85 m, beam B = 0.55 m, rho = 1000 kg/m^3):

* added mass (surge) X_u' = -1.0 kg: m1 = 7.5 kg, 15 % of m (math.md's example value; small
  bodies moving lengthwise have 5-20 %).
* added mass (sway) Y_v' = -2.14 kg: m2 = 8.64 kg. Strip theory with the 2-D added mass of
  a surface-piercing plate of depth T (half of a submerged plate of span 2T, the free surface
  being a mirror), rho pi T^2 / 2 per metre, over the length L:
  1000 x pi x 0.04^2 / 2 x 0.85 = 2.14 kg (33 % of m).
* added inertia N_r' = -0.05 kg m^2: m3 = 0.158 kg m^2 (math.md's example, +46 % of I).
* k1 = m22/m11 = 1.151, k2 = -m11/m22 = -0.868, k3 = (m11 - m22)/m33 = -7.19 1/m^2, as
  formula 12 defines them (k3 u v is the Munk moment: destabilising, since m22 > m11).
* quadratic damping from the drag equation 1/2 rho C_d A:
  surge X_uu = 1/2 x 1000 x 0.25 x (B T = 0.022 m^2) = 2.75 N s^2/m^2 (C_d = 0.25: a blunt
  shallow hull with a raked bow, pressure plus friction drag; ITTC-57 friction alone at
  Re = 8.5e5 over about 0.6 m^2 wetted area gives 1.5 N at 1 m/s),
  sway Y_vv = 1/2 x 1000 x 1.0 x (L T = 0.034 m^2) = 17 N s^2/m^2 (cross-flow C_d = 1),
  yaw N_rr = 1/2 rho C_d T L^4 / 32 = 0.326 N m s^2 (the sway cross-flow drag integrated along
  the hull, |x|^3 over [-L/2, L/2]).
* linear damping from time constants (Fossen's MSS otter.m uses the same construction):
  surge X_u = m1 / 7.5 s = 1.0 N s/m (laminar friction and wave radiation at low speed),
  sway Y_v = m2 / 1 s = 8.64 N s/m, yaw N_r = m3 / 1 s = 0.158 N m s.

Consequences: surge drag at 1 m/s is 1.0 + 2.75 = 3.75 N (25 % of the 15 N water thrust
limit of ``cdr_control.mixing.water_drive_limits``; with a -0.5 m/s^2 disturbance 7.5 N, half
of it); top speed at 15 N is 2.2 m/s; yaw at the water bound 1.5 rad/s needs 0.97 N m of
7.5 N m. The paper's section 5.2 speed scenario (-3 m/s^2 on water, drag lumped into it) does
not fit inside 15 N at m1 = 7.5 kg (22.5 N): run it with ``water_parameters(damping=False)``
and limits chosen for it (the paper's Assumption 5: the drive is adequate).

``Plant`` integrates this model with fixed-step RK4 and zero-order-hold inputs, clips the
inputs per wheel with the drive limits of the active domain, applies the disturbance profile
and drift, and switches domain on a terrain map. ``Plant.step`` is one function with the four
RK4 stages inlined (the hot loop of every closed-loop study), with a second copy of the stages
for sets without hydrodynamic damping that skips the drag terms and a third for the ground set
(no damping, k1 = 1, k2 = -1, k3 = 0) that also skips the products with 1, -1 and 0;
disturbances and drift are piecewise constant and evaluated only when they can change.
``rk4_step`` is the plain reference implementation and the tests check that every copy
agrees with it to 1e-15.
Cost (CPython 3.12, this 2-core AMD EPYC, best of 200 x 10,000 steps, other jobs running):
2.1 us (ground), 2.4 us (ground, paper disturbances, body drift), 2.4 us (water), 2.7 us
(water, paper disturbances, current).
"""

from dataclasses import asdict, dataclass, fields
import math
from typing import Callable, Mapping, Optional, Tuple

from cdr_control.mixing import DriveLimits, ground_drive_limits, water_drive_limits
from cdr_sim.disturbances import as_drift, DisturbanceProfile, DriftLike, INF

DOMAINS = ('ground', 'water')

#: Nominal mass [kg] and yaw inertia [kg m^2] of the robot (paper, Table 1).
MASS = 6.5
INERTIA = 0.108
#: Lateral grip of the wheels on the ground [1/s] (our choice, see the module docstring).
GROUND_LATERAL_GRIP = 50.0

#: Water parameters and where they come from (module docstring).
RHO_WATER = 1000.0
HULL_LENGTH = 0.85
HULL_BEAM = 0.55
IMMERSED_DEPTH = 0.04
DRAG_COEFFICIENT_SURGE = 0.25
DRAG_COEFFICIENT_CROSS = 1.0
ADDED_MASS_SURGE = 1.0
ADDED_MASS_SWAY = RHO_WATER * math.pi * IMMERSED_DEPTH ** 2 / 2.0 * HULL_LENGTH
ADDED_INERTIA_YAW = 0.05
TIME_CONSTANT_SURGE = 7.5
TIME_CONSTANT_SWAY = 1.0
TIME_CONSTANT_YAW = 1.0

_MASS_KEYS = ('m1', 'm2', 'm3', 'm', 'I')
_DAMPING_KEYS = ('X_u', 'X_uu', 'Y_v', 'Y_vv', 'N_r', 'N_rr', 'lateral_grip')


def _check_number(key: str, value) -> float:
    """Return ``value`` as a float; ValueError naming the key when it is not a finite number."""
    if isinstance(value, (bool, str, bytes)):
        raise ValueError(f'{key}: must be a finite number, got {value!r}')
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{key}: must be a finite number, got {value!r}') from None
    if not math.isfinite(f):
        raise ValueError(f'{key}: must be finite, got {value!r}')
    return f


@dataclass(frozen=True)
class ModelParameters:
    """
    Parameters of the unified model (formula 12) for one domain.

    Masses m1, m2 [kg], inertia m3 [kg m^2], coupling coefficients k1, k2, k3, damping as
    positive magnitudes (X_u [N s/m], X_uu [N s^2/m^2], Y_v, Y_vv likewise, N_r [N m s],
    N_rr [N m s^2]), ``lateral_grip`` [1/s] (wheels on the ground), the nominal m [kg] and
    I [kg m^2] the controllers assume, and the ``domain`` the set belongs to.
    Validated on construction: masses > 0, damping >= 0, everything finite.
    """

    m1: float
    m2: float
    m3: float
    k1: float = 1.0
    k2: float = -1.0
    k3: float = 0.0
    X_u: float = 0.0
    X_uu: float = 0.0
    Y_v: float = 0.0
    Y_vv: float = 0.0
    N_r: float = 0.0
    N_rr: float = 0.0
    lateral_grip: float = 0.0
    m: float = MASS
    I: float = INERTIA  # noqa: E741  (the paper's symbol)
    domain: str = 'ground'

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == 'domain':
                continue
            value = _check_number(f.name, getattr(self, f.name))
            if f.name in _MASS_KEYS and not value > 0.0:
                raise ValueError(f'{f.name}: must be > 0 (a mass or inertia), got {value!r}')
            if f.name in _DAMPING_KEYS and value < 0.0:
                raise ValueError(f'{f.name}: must be >= 0 (damping is a positive magnitude), '
                                 f'got {value!r}')
            object.__setattr__(self, f.name, value)
        if self.domain not in DOMAINS:
            raise ValueError(f"domain: must be 'ground' or 'water', got {self.domain!r}")

    def to_mapping(self) -> dict:
        """Flat mapping with the field names as keys ('m1', 'X_uu', 'lateral_grip', ...)."""
        return asdict(self)

    @classmethod
    def from_mapping(cls, mapping: Mapping,
                     base: Optional['ModelParameters'] = None) -> 'ModelParameters':
        """
        Build from a flat mapping (e.g. the ``plant`` section of config/water.yaml).

        Keys are the field names. Keys missing from ``mapping`` come from ``base``; without a
        base, m1, m2 and m3 are required and the rest take the dataclass defaults. ValueError
        naming the key and the rule on an unknown key or an invalid value.
        """
        if not isinstance(mapping, Mapping):
            raise ValueError(f'model parameters must be a mapping, got {type(mapping).__name__}')
        known = {f.name for f in fields(cls)}
        values = base.to_mapping() if base is not None else {}
        for key, value in mapping.items():
            if key not in known:
                raise ValueError(f'{key}: unknown model parameter (known: {sorted(known)})')
            if key != 'domain':
                value = _check_number(key, value)
            values[key] = value
        missing = [k for k in ('m1', 'm2', 'm3') if k not in values]
        if missing:
            raise ValueError(f'{missing[0]}: required model parameter is missing')
        return cls(**values)

    def replace(self, **changes) -> 'ModelParameters':
        """Return a copy with some fields changed (validated)."""
        values = self.to_mapping()
        values.update(changes)
        return ModelParameters(**values)

    def coupling_consistent(self, tol: float = 1e-9) -> bool:
        """Return True when k1, k2, k3 follow from m1, m2, m3 as formula 12 defines them."""
        k1, k2, k3 = water_coupling(self.m1, self.m2, self.m3)
        return (abs(self.k1 - k1) <= tol * max(1.0, abs(k1))
                and abs(self.k2 - k2) <= tol * max(1.0, abs(k2))
                and abs(self.k3 - k3) <= tol * max(1.0, abs(k3)))


def water_coupling(m1: float, m2: float, m3: float) -> Tuple[float, float, float]:
    """Return (k1, k2, k3) = (m22/m11, -m11/m22, (m11 - m22)/m33) (formula 12, water)."""
    return m2 / m1, -m1 / m2, (m1 - m2) / m3


def ground_parameters(lateral_grip: float = GROUND_LATERAL_GRIP, m: float = MASS,
                      I: float = INERTIA) -> ModelParameters:  # noqa: E741
    """Ground set: m1 = m2 = m, m3 = I, k1 = 1, k2 = -1, k3 = 0, no water force, wheel grip."""
    return ModelParameters(m1=m, m2=m, m3=I, k1=1.0, k2=-1.0, k3=0.0, lateral_grip=lateral_grip,
                           m=m, I=I, domain='ground')


def water_parameters(damping: bool = True, m: float = MASS, I: float = INERTIA,  # noqa: E741
                     **overrides) -> ModelParameters:
    """
    Water set: added masses, k from the masses, linear + quadratic damping (module docstring).

    ``damping=False`` drops the hydrodynamic damping (the paper's section 5.2 view, where the
    water resistance is lumped into the disturbance). ``overrides`` change single fields;
    k1, k2, k3 are recomputed from the masses unless given.
    """
    m1 = overrides.pop('m1', m + ADDED_MASS_SURGE)
    m2 = overrides.pop('m2', m + ADDED_MASS_SWAY)
    m3 = overrides.pop('m3', I + ADDED_INERTIA_YAW)
    k1, k2, k3 = water_coupling(m1, m2, m3)
    values = {'m1': m1, 'm2': m2, 'm3': m3, 'k1': k1, 'k2': k2, 'k3': k3, 'm': m, 'I': I,
              'domain': 'water'}
    if damping:
        values.update(
            X_u=m1 / TIME_CONSTANT_SURGE,
            X_uu=0.5 * RHO_WATER * DRAG_COEFFICIENT_SURGE * HULL_BEAM * IMMERSED_DEPTH,
            Y_v=m2 / TIME_CONSTANT_SWAY,
            Y_vv=0.5 * RHO_WATER * DRAG_COEFFICIENT_CROSS * HULL_LENGTH * IMMERSED_DEPTH,
            N_r=m3 / TIME_CONSTANT_YAW,
            N_rr=0.5 * RHO_WATER * DRAG_COEFFICIENT_CROSS * IMMERSED_DEPTH * HULL_LENGTH ** 4
            / 32.0,
        )
    values.update(overrides)
    return ModelParameters(**values)


def default_parameters(domain: str) -> ModelParameters:
    """Return ``ground_parameters()`` or ``water_parameters()``."""
    if domain == 'ground':
        return ground_parameters()
    if domain == 'water':
        return water_parameters()
    raise ValueError(f"domain must be 'ground' or 'water', got {domain!r}")


# -- the model, plain (reference) form -------------------------------------------------------

State = Tuple[float, float, float, float, float, float]
_ZERO3 = (0.0, 0.0, 0.0)
_ZERO4 = (0.0, 0.0, 0.0, 0.0)


def derivatives(params: ModelParameters, state: State, thrust: float, torque: float,
                accel: Tuple[float, float, float] = _ZERO3,
                drift: Tuple[float, float, float, float] = _ZERO4) -> State:
    """
    Time derivative of the state (formula 1 and formula 12).

    ``accel`` = (a_u, a_v, a_r) disturbance accelerations; ``drift`` = (body_u, body_v,
    east, north) velocities added kinematically (body drift and water current).
    """
    x, y, psi, u, v, r = state
    a_u, a_v, a_r = accel
    d_u, d_v, c_e, c_n = drift
    p = params
    c = math.cos(psi)
    s = math.sin(psi)
    ug = u + d_u
    vg = v + d_v
    return (
        ug * c - vg * s + c_e,
        ug * s + vg * c + c_n,
        r,
        p.k1 * v * r - (p.X_u + p.X_uu * abs(u)) * u / p.m1 + thrust / p.m1 + a_u,
        p.k2 * u * r - (p.Y_v + p.Y_vv * abs(v)) * v / p.m2 - p.lateral_grip * v + a_v,
        p.k3 * u * v - (p.N_r + p.N_rr * abs(r)) * r / p.m3 + torque / p.m3 + a_r,
    )


def rk4_step(params: ModelParameters, state: State, thrust: float, torque: float,
             accel: Tuple[float, float, float] = _ZERO3, dt: float = 0.001,
             drift: Tuple[float, float, float, float] = _ZERO4) -> State:
    """
    One classical RK4 step of the model with zero-order-hold inputs (no clipping).

    The reference implementation: ``Plant.step`` inlines the same arithmetic for speed.
    ValueError on a non-finite input or a non-positive dt.
    """
    for name, value in (('thrust', thrust), ('torque', torque), ('dt', dt)):
        if not math.isfinite(value):
            raise ValueError(f'{name} must be finite, got {value!r}')
    if not dt > 0.0:
        raise ValueError(f'dt must be > 0, got {dt!r}')
    for value in tuple(state) + tuple(accel) + tuple(drift):
        if not math.isfinite(value):
            raise ValueError(f'state, accel and drift must be finite, got {value!r}')

    def f(s):
        return derivatives(params, s, thrust, torque, accel, drift)

    def add(s, k, h):
        return tuple(si + h * ki for si, ki in zip(s, k))

    k1 = f(state)
    k2 = f(add(state, k1, 0.5 * dt))
    k3 = f(add(state, k2, 0.5 * dt))
    k4 = f(add(state, k3, dt))
    return tuple(s + dt / 6.0 * (a + 2.0 * b + 2.0 * c + d)
                 for s, a, b, c, d in zip(state, k1, k2, k3, k4))


class UnifiedModel:
    """The model of formula 12 for one parameter set: ``derivatives`` and an RK4 ``step``."""

    __slots__ = ('params',)

    def __init__(self, params: ModelParameters) -> None:
        if not isinstance(params, ModelParameters):
            raise ValueError(f'params must be ModelParameters, got {type(params).__name__}')
        self.params = params

    def derivatives(self, state: State, thrust: float, torque: float,
                    accel=_ZERO3, drift=_ZERO4) -> State:
        """Return the state derivative (see the module function ``derivatives``)."""
        return derivatives(self.params, state, thrust, torque, accel, drift)

    def step(self, state: State, thrust: float, torque: float, accel=_ZERO3,
             dt: float = 0.001, drift=_ZERO4) -> State:
        """Integrate one RK4 step from ``state`` and return the new state (``rk4_step``)."""
        return rk4_step(self.params, state, thrust, torque, accel, dt, drift)


# -- the plant -------------------------------------------------------------------------------

def _coefficients(p: ModelParameters, limits: DriveLimits) -> tuple:
    """Per-domain constants of the inlined step (one tuple: a single load and unpack)."""
    return (p.k1, p.k2, p.k3,
            p.X_u / p.m1, p.X_uu / p.m1,
            p.Y_v / p.m2 + p.lateral_grip, p.Y_vv / p.m2,
            p.N_r / p.m3, p.N_rr / p.m3,
            1.0 / p.m1, 1.0 / p.m3,
            limits.wheel_force, 0.5 / limits.axle_length, limits.axle_length,
            _stage_kind(p))


#: Which copy of the RK4 stages ``Plant.step`` runs (``_stage_kind``).
_STAGES_UNIT_COUPLING = 0
_STAGES_UNDAMPED = 1
_STAGES_DAMPED = 2


def _stage_kind(p: ModelParameters) -> int:
    """
    Return the copy of the RK4 stages that fits a parameter set.

    Damped (hydrodynamic damping): the full stages. Undamped with the ground's coupling
    k1 = 1, k2 = -1, k3 = 0: the products with 1, -1 and 0 are left out (exact in IEEE
    arithmetic: 1 v r = v r, (-u) r = -(u r), and 0 u v + c = c for every c but a negative
    zero, whose sign is the only thing that can differ). Otherwise the undamped stages.
    """
    if p.X_u or p.X_uu or p.Y_vv or p.N_r or p.N_rr:
        return _STAGES_DAMPED
    if p.k1 == 1.0 and p.k2 == -1.0 and p.k3 == 0.0:
        return _STAGES_UNIT_COUPLING
    return _STAGES_UNDAMPED


def _per_domain(value, default, kind: type, name: str) -> dict:
    if value is None:
        return {d: default(d) for d in DOMAINS}
    if isinstance(value, kind):
        return {d: value for d in DOMAINS}
    if isinstance(value, Mapping):
        unknown = set(value) - set(DOMAINS)
        if unknown:
            raise ValueError(f'{name}: unknown domain {sorted(unknown)[0]!r}')
        result = {d: (value[d] if d in value else default(d)) for d in DOMAINS}
        for d, v in result.items():
            if v is not None and not isinstance(v, kind):
                raise ValueError(f'{name}[{d!r}] must be a {kind.__name__}, got {v!r}')
        return result
    raise ValueError(f'{name} must be a {kind.__name__} or a mapping domain -> '
                     f'{kind.__name__}, got {value!r}')


def _default_limits(domain: str) -> DriveLimits:
    return ground_drive_limits() if domain == 'ground' else water_drive_limits()


class Plant:
    """
    The simulated robot: state, time, domain, disturbances, drift, drive limits, terrain.

    ``Plant(ground_parameters(), state=(2.0, 1.0, 0.0, 0.0, 0.0, 0.0), seed=1)``.

    Parameters
    ----------
    params : ModelParameters, optional
        Parameters of the starting domain (``params.domain``); the other domain keeps its
        default set. Same as passing ``ground=`` or ``water=``.
    state : tuple
        Initial (x, y, psi, u, v, r); finite.
    seed : int or str, optional
        When given, every random disturbance is re-seeded from it (one number makes a run
        reproducible; Monte Carlo runs pass different seeds). Otherwise the disturbances keep
        their own seeds.
    ground, water : ModelParameters, optional
        The two parameter sets (defaults ``ground_parameters()``, ``water_parameters()``).
    domain : str, optional
        Starting domain, 'ground' or 'water' (default: ``params.domain`` or 'ground').
    disturbance : DisturbanceProfile or mapping domain -> DisturbanceProfile, optional
        Disturbance accelerations; a mapping applies the profile of the active domain.
    drift : BodyDrift, Current, DriftSum or iterable of them, optional
        Velocities added kinematically (each drift has the domains it acts in).
    limits : DriveLimits or mapping domain -> DriveLimits, optional
        Drive limits that clip the inputs per wheel (defaults: ``ground_drive_limits()``,
        ``water_drive_limits()``). Pass ``DriveLimits(motor_torque=1e9)`` for no clipping.
    terrain : callable (x, y) -> 'ground' | 'water', optional
        Decides the domain at the start of every step (the plant's domain is the truth).
    time : float
        Start time [s].

    """

    __slots__ = ('_s', '_t_ns', '_dt', '_dt_ns', '_h', '_domain', '_params', '_limits',
                 '_coefs', '_c', '_profiles', '_profile', '_drift', '_next', '_drift_next',
                 '_ext', 'terrain', 'clipped', 'clip_count', 'nonfinite_count',
                 'applied_thrust', 'applied_torque', 'domain_switches')

    def __init__(self, params: Optional[ModelParameters] = None,
                 state: State = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), seed=None, *,
                 ground: Optional[ModelParameters] = None,
                 water: Optional[ModelParameters] = None, domain: Optional[str] = None,
                 disturbance=None, drift: DriftLike = None, limits=None,
                 terrain: Optional[Callable[[float, float], str]] = None,
                 time: float = 0.0) -> None:
        sets = {'ground': ground, 'water': water}
        if params is not None:
            if not isinstance(params, ModelParameters):
                raise ValueError(f'params must be ModelParameters, got {params!r}')
            if sets[params.domain] is not None and sets[params.domain] is not params:
                raise ValueError(f'params and {params.domain}= both given')
            sets[params.domain] = params
            if domain is None:
                domain = params.domain
        for d in DOMAINS:
            if sets[d] is None:
                sets[d] = default_parameters(d)
            elif not isinstance(sets[d], ModelParameters):
                raise ValueError(f'{d} must be ModelParameters, got {sets[d]!r}')
        self._params = sets
        self._limits = _per_domain(limits, _default_limits, DriveLimits, 'limits')
        self._coefs = {d: _coefficients(sets[d], self._limits[d]) for d in DOMAINS}
        profiles = _per_domain(disturbance, lambda d: None, DisturbanceProfile, 'disturbance')
        self._profiles = profiles
        if seed is not None:
            self.reseed(seed)
        self._drift = as_drift(drift)
        if terrain is not None and not callable(terrain):
            raise ValueError(f'terrain must be callable (x, y) -> domain, got {terrain!r}')
        self.terrain = terrain
        self._dt = None
        self._dt_ns = 0
        self._h = (0.0, 0.0, 0.0)
        self.reset(state, time, domain if domain is not None else 'ground')

    # -- set-up ------------------------------------------------------------------------------
    def reset(self, state: Optional[State] = None, time: float = 0.0,
              domain: Optional[str] = None) -> None:
        """Restart: state, time, domain, counters; random disturbances replay from the start."""
        if state is None:
            state = self._s
        state = tuple(float(v) for v in state)
        if len(state) != 6 or not all(math.isfinite(v) for v in state):
            raise ValueError(f'state must be 6 finite numbers (x, y, psi, u, v, r), got {state!r}')
        if not math.isfinite(time):
            raise ValueError(f'time must be finite, got {time!r}')
        self._s = state
        self._t_ns = int(round(time * 1e9))
        self._set_domain(domain if domain is not None else self._domain)
        for profile in self._unique_profiles():
            profile.reset()
        self.clipped = False
        self.clip_count = 0
        self.nonfinite_count = 0
        self.domain_switches = 0
        self.applied_thrust = 0.0
        self.applied_torque = 0.0

    def reseed(self, seed) -> None:
        """Re-seed every random disturbance from ``seed`` (per domain and channel)."""
        seen = {}
        for d in DOMAINS:
            profile = self._profiles[d]
            if profile is not None and id(profile) not in seen:
                seen[id(profile)] = d
                profile.reseed(f'{seed}/{d}')

    def _unique_profiles(self):
        seen = {}
        for profile in self._profiles.values():
            if profile is not None:
                seen[id(profile)] = profile
        return list(seen.values())

    def _set_domain(self, domain: str) -> None:
        if domain not in DOMAINS:
            raise ValueError(f"domain must be 'ground' or 'water', got {domain!r}")
        self._domain = domain
        self._c = self._coefs[domain]
        self._profile = self._profiles[domain]
        self._next = -INF          # re-evaluate disturbances and drift for this domain
        self._drift_next = -INF
        self._ext = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def set_domain(self, domain: str) -> None:
        """Switch to 'ground' or 'water' now; u, v, r stay continuous."""
        if domain != self._domain:
            self._set_domain(domain)
            self.domain_switches += 1

    def _refresh(self, t: float) -> None:
        """Evaluate the disturbance profile and the drift at time t (they are piecewise const)."""
        ext = self._ext
        t_next = INF
        if self._profile is not None:
            au, av, ar, t_next = self._profile.segment(t)
        else:
            au = av = ar = 0.0
        if self._drift is not None:
            if t >= self._drift_next:
                bu, bv, ve, vn, tn = self._drift.segment(t, self._domain)
                self._drift_next = tn - 5e-10
            else:
                bu, bv, ve, vn = ext[3:]
            if self._drift_next < t_next:
                t_next = self._drift_next
        else:
            bu = bv = ve = vn = 0.0
        self._ext = (au, av, ar, bu, bv, ve, vn)
        # In nanoseconds, half a nanosecond early: float rounding never delays a change.
        self._next = t_next * 1e9 - 0.5

    # -- read-outs ---------------------------------------------------------------------------
    @property
    def state(self) -> State:
        """Return (x, y, psi, u, v, r): ENU pose, velocity relative to the ground / water."""
        return self._s

    @property
    def time(self) -> float:
        """Return the simulated time [s] (kept in integer nanoseconds: no drift over long runs)."""
        return self._t_ns * 1e-9

    @property
    def domain(self) -> str:
        """Return the active domain, 'ground' or 'water'."""
        return self._domain

    @property
    def params(self) -> ModelParameters:
        """Return the active domain's model parameters."""
        return self._params[self._domain]

    def parameters(self, domain: str) -> ModelParameters:
        """Return the model parameters of a domain."""
        return self._params[domain]

    @property
    def limits(self) -> DriveLimits:
        """Return the active domain's drive limits."""
        return self._limits[self._domain]

    def drive_limits(self, domain: str) -> DriveLimits:
        """Return the drive limits of a domain."""
        return self._limits[domain]

    def disturbance(self) -> Tuple[float, float, float]:
        """Return the disturbance accelerations (a_u, a_v, a_r) in force now."""
        if self._t_ns >= self._next:
            self._refresh(self._t_ns * 1e-9)
        return self._ext[:3]

    def drift_velocity(self) -> Tuple[float, float, float, float]:
        """Return the drift velocities (body_u, body_v, east, north) in force now."""
        if self._t_ns >= self._next:
            self._refresh(self._t_ns * 1e-9)
        return self._ext[3:]

    def odometry(self) -> State:
        """
        Return what a sensor sees: (x, y, psi, u_og, v_og, r).

        u_og, v_og: the over-ground velocity in the body frame, drift and current included.
        """
        if self._t_ns >= self._next:
            self._refresh(self._t_ns * 1e-9)
        x, y, psi, u, v, r = self._s
        _, _, _, bu, bv, ve, vn = self._ext
        if ve or vn:
            c = math.cos(psi)
            s = math.sin(psi)
            return x, y, psi, u + bu + ve * c + vn * s, v + bv - ve * s + vn * c, r
        return x, y, psi, u + bu, v + bv, r

    def velocity_over_ground(self) -> Tuple[float, float]:
        """Return the over-ground velocity (east, north) [m/s]."""
        x, y, psi, u, v, r = self.odometry()
        c = math.cos(psi)
        s = math.sin(psi)
        return u * c - v * s, u * s + v * c

    def diagnostics(self) -> dict:
        """Return the counters and the last applied inputs (floats, ints, str)."""
        return {'time': self.time, 'domain': self._domain,
                'clipped': self.clipped, 'clip_count': self.clip_count,
                'nonfinite_count': self.nonfinite_count,
                'domain_switches': self.domain_switches,
                'applied_thrust': self.applied_thrust, 'applied_torque': self.applied_torque}

    # -- the hot loop ------------------------------------------------------------------------
    def step(self, thrust: float, torque: float, dt: float = 0.001) -> State:
        """
        Advance by one fixed RK4 step of ``dt`` s with (F_u, T_r) held; return the new state.

        The inputs are clipped per wheel by the active domain's drive limits (``clipped``,
        ``clip_count``); a non-finite input counts as zero (``nonfinite_count``). The terrain
        map (if any) picks the domain at the start of the step; the disturbances and drift are
        those at the start of the step (zero-order hold).
        """
        # Everything below is inlined on purpose (no helper calls, locals only): this is the
        # hot loop of every closed-loop study. rk4_step is the readable reference; the tests
        # check that both give the same numbers.
        if dt != self._dt:
            self._set_dt(dt)
        x, y, p, u, v, r = self._s
        if self.terrain is not None:
            domain = self.terrain(x, y)
            if domain != self._domain:
                self.set_domain(domain)
        t_ns = self._t_ns
        if t_ns >= self._next:
            self._refresh(t_ns * 1e-9)
        k1, k2, k3, ul, uq, vl, vq, rl, rq, im1, im3, fw, hil, axle, stages = self._c
        au, av, ar, bu, bv, ve, vn = self._ext

        # Inputs: non-finite -> 0 (counted), then per-wheel clipping.
        thrust = float(thrust)
        torque = float(torque)
        check = thrust + torque
        if check - check != 0.0:                  # NaN or inf in either
            self.nonfinite_count += 1
            if thrust - thrust != 0.0:
                thrust = 0.0
            if torque - torque != 0.0:
                torque = 0.0
        half_f = 0.5 * thrust
        half_t = hil * torque
        left = half_f - half_t
        right = half_f + half_t
        if left > fw or left < -fw or right > fw or right < -fw:
            left = fw if left > fw else (-fw if left < -fw else left)
            right = fw if right > fw else (-fw if right < -fw else right)
            thrust = left + right
            torque = (right - left) * axle
            self.clipped = True
            self.clip_count += 1
        else:
            self.clipped = False
        self.applied_thrust = thrust
        self.applied_torque = torque
        cu = thrust * im1 + au
        cr = torque * im3 + ar
        h, h2, h6 = self._h
        cos = math.cos
        sin = math.sin

        if stages == 0:                           # _STAGES_UNIT_COUPLING: the ground set
            # u' = v r + F/m1 + a_u, v' = -(u r) - g_lat v + a_v (as a_v - (u r + g_lat v),
            # the same rounding), r' = T/m3 + a_r.
            c = cos(p)
            s = sin(p)
            ug = u + bu
            wg = v + bv
            dx1 = ug * c - wg * s
            dy1 = ug * s + wg * c
            du1 = v * r + cu
            dv1 = av - (u * r + vl * v)
            u2 = u + h2 * du1
            v2 = v + h2 * dv1
            r2 = r + h2 * cr
            q = p + h2 * r
            c = cos(q)
            s = sin(q)
            ug = u2 + bu
            wg = v2 + bv
            dx2 = ug * c - wg * s
            dy2 = ug * s + wg * c
            du2 = v2 * r2 + cu
            dv2 = av - (u2 * r2 + vl * v2)
            u3 = u + h2 * du2
            v3 = v + h2 * dv2
            r3 = r2
            q = p + h2 * r2
            c = cos(q)
            s = sin(q)
            ug = u3 + bu
            wg = v3 + bv
            dx3 = ug * c - wg * s
            dy3 = ug * s + wg * c
            du3 = v3 * r3 + cu
            dv3 = av - (u3 * r3 + vl * v3)
            u4 = u + h * du3
            v4 = v + h * dv3
            r4 = r + h * cr
            q = p + h * r3
            c = cos(q)
            s = sin(q)
            ug = u4 + bu
            wg = v4 + bv
            dx4 = ug * c - wg * s
            dy4 = ug * s + wg * c
            du4 = v4 * r4 + cu
            dv4 = av - (u4 * r4 + vl * v4)
            dr1 = dr2 = dr3 = dr4 = cr
        elif stages == 2:                         # _STAGES_DAMPED
            # Stage 1
            c = cos(p)
            s = sin(p)
            ug = u + bu
            wg = v + bv
            dx1 = ug * c - wg * s
            dy1 = ug * s + wg * c
            du1 = k1 * v * r - (ul + uq * (u if u >= 0.0 else -u)) * u + cu
            dv1 = k2 * u * r - (vl + vq * (v if v >= 0.0 else -v)) * v + av
            dr1 = k3 * u * v - (rl + rq * (r if r >= 0.0 else -r)) * r + cr
            # Stage 2
            u2 = u + h2 * du1
            v2 = v + h2 * dv1
            r2 = r + h2 * dr1
            q = p + h2 * r
            c = cos(q)
            s = sin(q)
            ug = u2 + bu
            wg = v2 + bv
            dx2 = ug * c - wg * s
            dy2 = ug * s + wg * c
            du2 = k1 * v2 * r2 - (ul + uq * (u2 if u2 >= 0.0 else -u2)) * u2 + cu
            dv2 = k2 * u2 * r2 - (vl + vq * (v2 if v2 >= 0.0 else -v2)) * v2 + av
            dr2 = k3 * u2 * v2 - (rl + rq * (r2 if r2 >= 0.0 else -r2)) * r2 + cr
            # Stage 3
            u3 = u + h2 * du2
            v3 = v + h2 * dv2
            r3 = r + h2 * dr2
            q = p + h2 * r2
            c = cos(q)
            s = sin(q)
            ug = u3 + bu
            wg = v3 + bv
            dx3 = ug * c - wg * s
            dy3 = ug * s + wg * c
            du3 = k1 * v3 * r3 - (ul + uq * (u3 if u3 >= 0.0 else -u3)) * u3 + cu
            dv3 = k2 * u3 * r3 - (vl + vq * (v3 if v3 >= 0.0 else -v3)) * v3 + av
            dr3 = k3 * u3 * v3 - (rl + rq * (r3 if r3 >= 0.0 else -r3)) * r3 + cr
            # Stage 4
            u4 = u + h * du3
            v4 = v + h * dv3
            r4 = r + h * dr3
            q = p + h * r3
            c = cos(q)
            s = sin(q)
            ug = u4 + bu
            wg = v4 + bv
            dx4 = ug * c - wg * s
            dy4 = ug * s + wg * c
            du4 = k1 * v4 * r4 - (ul + uq * (u4 if u4 >= 0.0 else -u4)) * u4 + cu
            dv4 = k2 * u4 * r4 - (vl + vq * (v4 if v4 >= 0.0 else -v4)) * v4 + av
            dr4 = k3 * u4 * v4 - (rl + rq * (r4 if r4 >= 0.0 else -r4)) * r4 + cr
        else:
            # _STAGES_UNDAMPED: the four stages without hydrodynamic damping (a water set
            # with damping=False, a custom set): only the sway grip remains.
            c = cos(p)
            s = sin(p)
            ug = u + bu
            wg = v + bv
            dx1 = ug * c - wg * s
            dy1 = ug * s + wg * c
            du1 = k1 * v * r + cu
            dv1 = k2 * u * r - vl * v + av
            dr1 = k3 * u * v + cr
            u2 = u + h2 * du1
            v2 = v + h2 * dv1
            r2 = r + h2 * dr1
            q = p + h2 * r
            c = cos(q)
            s = sin(q)
            ug = u2 + bu
            wg = v2 + bv
            dx2 = ug * c - wg * s
            dy2 = ug * s + wg * c
            du2 = k1 * v2 * r2 + cu
            dv2 = k2 * u2 * r2 - vl * v2 + av
            dr2 = k3 * u2 * v2 + cr
            u3 = u + h2 * du2
            v3 = v + h2 * dv2
            r3 = r + h2 * dr2
            q = p + h2 * r2
            c = cos(q)
            s = sin(q)
            ug = u3 + bu
            wg = v3 + bv
            dx3 = ug * c - wg * s
            dy3 = ug * s + wg * c
            du3 = k1 * v3 * r3 + cu
            dv3 = k2 * u3 * r3 - vl * v3 + av
            dr3 = k3 * u3 * v3 + cr
            u4 = u + h * du3
            v4 = v + h * dv3
            r4 = r + h * dr3
            q = p + h * r3
            c = cos(q)
            s = sin(q)
            ug = u4 + bu
            wg = v4 + bv
            dx4 = ug * c - wg * s
            dy4 = ug * s + wg * c
            du4 = k1 * v4 * r4 + cu
            dv4 = k2 * u4 * r4 - vl * v4 + av
            dr4 = k3 * u4 * v4 + cr

        # The current (ve, vn) is constant over the step: its RK4 weights sum to h.
        x += h6 * (dx1 + 2.0 * (dx2 + dx3) + dx4) + h * ve
        y += h6 * (dy1 + 2.0 * (dy2 + dy3) + dy4) + h * vn
        p += h6 * (r + 2.0 * (r2 + r3) + r4)
        u += h6 * (du1 + 2.0 * (du2 + du3) + du4)
        v += h6 * (dv1 + 2.0 * (dv2 + dv3) + dv4)
        r += h6 * (dr1 + 2.0 * (dr2 + dr3) + dr4)
        check = x + y + p + u + v + r
        if check - check != 0.0:
            raise FloatingPointError(
                f'plant state became non-finite at t = {t_ns * 1e-9:.6f} s (dt = {h} s too '
                f'large for the dynamics, or an extreme state); state kept at {self._s!r}')
        state = (x, y, p, u, v, r)
        self._s = state
        self._t_ns = t_ns + self._dt_ns
        return state

    def _set_dt(self, dt: float) -> None:
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) \
                or not dt > 0.0:
            raise ValueError(f'dt must be a finite number > 0, got {dt!r}')
        dt_ns = int(round(dt * 1e9))
        if dt_ns < 1:
            raise ValueError(f'dt must be at least 1 ns, got {dt!r}')
        self._dt = dt
        self._dt_ns = dt_ns
        self._h = (float(dt), 0.5 * dt, dt / 6.0)

    def run(self, thrust: float, torque: float, duration: float, dt: float = 0.001) -> State:
        """Step with constant inputs for ``duration`` s (rounded to whole steps)."""
        n = int(round(duration / dt))
        state = self._s
        for _ in range(n):
            state = self.step(thrust, torque, dt)
        return state
