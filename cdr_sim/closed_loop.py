"""
Closed-loop runs in one process, no ROS: any guidance law and controllers against the plant.

Two entry points, both returning a :class:`RunLog` (numpy arrays, one per logged signal):

- :func:`run_mission`: a :class:`cdr_sim.scenarios.MissionScenario` with the full onboard
  step (:class:`cdr_control.pipeline.OnboardPipeline`: waypoint bookkeeping + guidance law +
  speed and yaw controllers) against :class:`cdr_sim.dynamics.Plant` (the unified 3-DOF model,
  RK4, drive limits, disturbances, drift, terrain)::

      from cdr_sim.closed_loop import run_mission
      from cdr_sim.scenarios import case1
      log = run_mission(case1(), guidance='flos')     # 28 s at 1 kHz, a fraction of a second
      log.t, log.x, log.y, log.y_e, log.psi_d, log.beta_hat ...

  The controller runs every ``control_period`` seconds (default: every plant step, the
  paper's 1 ms) on the plant's odometry (over-ground velocities, drift included: what a
  sensor sees), with the commands held over the plant sub-steps (zero-order hold). The
  domain the pipeline uses is the plant's true domain (an ideal terrain manager, no delay).
- :func:`run_control`: a :class:`cdr_sim.scenarios.ControlScenario` (the paper's section 5.2
  single-channel tests) with one controller of ``cdr_control.control``. The single-channel
  plants are the same ``Plant`` with the other channels at rest: surge only
  (u' = F_u / m1 + d, v = r = 0 stay 0), yaw only (psi' = r, r' = T_r / m3 + d, u = v = 0),
  and for the ideal second-order plant of the paper's Figure 11 a parameter set with
  m3 = 1/g and no coupling (x1 = psi, x2 = r: x2' = g u + d). The water phases use
  ``water_parameters(damping=False)``: the paper lumps the water resistance into its
  disturbance, and the true m1 = 7.5 kg / m3 = 0.158 kg m^2 differ from the 6.5 / 0.108 the
  controllers assume. Drive limits: the rated ground limits (25 N, 12.5 N m) in both domains
  (the paper's -3 m/s^2 on water needs 22.5 N at m1 = 7.5 kg, more than the 15 N the paddles
  give: the paper assumes an adequate drive).
"""

from itertools import chain
import math
import struct
import time as _time
from typing import Dict, Mapping, Optional, Sequence

from cdr_control.control import make_second_order_controller, make_speed_controller, \
    make_yaw_controller
from cdr_control.geometry import ssa
from cdr_control.mixing import DriveLimits, ground_drive_limits
from cdr_control.pipeline import DomainSettings, OnboardPipeline
from cdr_sim.disturbances import DisturbanceProfile, SumDisturbance
from cdr_sim.dynamics import ground_parameters, ModelParameters, Plant, water_parameters
from cdr_sim.scenarios import ControlScenario, MissionScenario
import numpy as np

__all__ = ['RunLog', 'MISSION_COLUMNS', 'CONTROL_COLUMNS', 'make_plant', 'make_pipeline',
           'mission_settings', 'run_mission', 'run_control']

#: The signals of a mission log, in order (SI units; angles in rad).
MISSION_COLUMNS = (
    't',            # time [s]
    'x', 'y', 'psi',  # pose (ENU)
    'u', 'v', 'r',  # odometry: over-ground body velocity (FLU) and yaw rate
    'psi_d',        # desired yaw (guidance), [-pi, pi)
    'psi_d_dot',    # its filtered rate
    'u_d',          # desired speed
    'y_e', 'x_e', 'phi',  # Frenet-Serret errors and the active segment's angle
    'beta_hat', 'g_hat', 'ye_hat',  # the law's estimates
    'segment',      # active segment's start waypoint
    'done',         # 1 once the last waypoint was reached
    'thrust', 'torque',  # commanded F_u [N], T_r [N m]
    'thrust_applied', 'torque_applied',  # after the plant's per-wheel clipping
    'clipped',      # 1 when the plant clipped the command
    'water',        # 1 on water, 0 on the ground (the plant's true domain)
    'speed_bound', 'yaw_rate_bound',  # the controllers' effective bounds
    'u_rel', 'v_rel',  # the plant's velocity relative to the ground / water
)

#: The signals of a control-scenario log.
CONTROL_COLUMNS = (
    't',
    'output',       # the controlled output: x1 (second order), psi (yaw) or u (speed)
    'state',        # the constrained state: x2, r or u
    'setpoint',     # y_d or u_d
    'error',        # output - setpoint (wrapped for yaw)
    'bound',        # the phase's bound on ``state``
    'bound_effective',  # the controller's effective bound
    'command',      # the controller's (saturated) output
    'applied',      # what the plant applied (per-wheel clipping)
    'disturbance',  # the true disturbance acceleration
    'eta_hat',      # the controller's disturbance estimate
    'sliding_gain',  # k2
    'virtual_control',  # alpha1 = r_d for yaw / second order (nan for speed)
)


class RunLog:
    """
    The logged signals of one run, one numpy array per signal, plus metadata.

    Attribute access gives a column (``log.y_e``); ``log['y_e']`` too. ``meta`` holds the
    scenario, the laws, the settings and the wall time.

    Parameters
    ----------
    columns : sequence of str
        The names of the columns.
    data : numpy.ndarray
        Shape (n_samples, n_columns).
    meta : dict
        Anything JSON-able that describes the run.

    """

    def __init__(self, columns: Sequence[str], data: np.ndarray, meta: dict) -> None:
        data = np.asarray(data, dtype=float)
        if data.ndim != 2:
            data = data.reshape(0, len(columns))
        if data.shape[1] != len(columns):
            raise ValueError(f'{data.shape[1]} data columns for {len(columns)} names')
        self.columns = tuple(columns)
        self.data = data
        self.meta = dict(meta)
        self._index = {c: i for i, c in enumerate(self.columns)}

    def __getattr__(self, name: str) -> np.ndarray:
        index = self.__dict__.get('_index')
        if index is not None and name in index:
            return self.data[:, index[name]]
        raise AttributeError(name)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self._index[name]]

    def __len__(self) -> int:
        return int(self.data.shape[0])

    def as_dict(self) -> Dict[str, np.ndarray]:
        """Return the columns as a dict of arrays."""
        return {c: self.data[:, i] for i, c in enumerate(self.columns)}

    def domain_names(self) -> np.ndarray:
        """Return 'ground' / 'water' per sample (mission logs)."""
        return np.where(self['water'] > 0.5, 'water', 'ground')

    def save_npz(self, path: str) -> None:
        """Write the columns (and the metadata as JSON text) to a .npz file."""
        import json
        np.savez_compressed(path, meta=json.dumps(self.meta), **self.as_dict())


# -- missions --------------------------------------------------------------------------------

def mission_settings(scenario: MissionScenario,
                     limits: Optional[Mapping[str, DriveLimits]] = None
                     ) -> Dict[str, DomainSettings]:
    """
    Return the pipeline's per-domain settings for a scenario.

    Desired speed and bounds come from the scenario, the saturation limits from the drive
    limits of each domain (default: those the plant uses).

    Parameters
    ----------
    scenario : MissionScenario
        The mission.
    limits : mapping, optional
        ``{'ground': DriveLimits, 'water': DriveLimits}``.

    Returns
    -------
    dict
        ``{'ground': DomainSettings, 'water': DomainSettings}``.

    """
    from cdr_control.mixing import water_drive_limits
    lim = {'ground': ground_drive_limits(), 'water': water_drive_limits()}
    if limits:
        lim.update(limits)
    return {d: DomainSettings(scenario.desired_speed[d], scenario.speed_bound[d],
                              scenario.yaw_rate_bound[d], lim[d].max_thrust,
                              lim[d].max_torque)
            for d in ('ground', 'water')}


def make_plant(scenario: MissionScenario, seed: Optional[int] = None,
               ground: Optional[ModelParameters] = None,
               water: Optional[ModelParameters] = None,
               limits: Optional[Mapping[str, DriveLimits]] = None) -> Plant:
    """
    Build the plant of a mission scenario (disturbances, drifts, terrain, start state).

    Parameters
    ----------
    scenario : MissionScenario
        The mission.
    seed : int, optional
        Seed of the random disturbances (default: the scenario's).
    ground : ModelParameters, optional
        Ground parameter set (default ``ground_parameters()``).
    water : ModelParameters, optional
        Water parameter set (default ``water_parameters()``).
    limits : mapping, optional
        Drive limits per domain (default: the plant's).

    Returns
    -------
    cdr_sim.dynamics.Plant
        At t = 0 in the start pose, in the start pose's domain.

    """
    seed = scenario.seed if seed is None else seed
    profiles = {}
    for d in ('ground', 'water'):
        spec = scenario.disturbances[d]
        profiles[d] = None if spec.is_zero else spec.build(f'{scenario.name}/{seed}/{d}')
    drift = [d.build() for d in scenario.drifts] or None
    terrain = scenario.terrain_map().domain_at if scenario.water else None
    kwargs = {}
    if limits:
        kwargs['limits'] = dict(limits)
    return Plant(state=scenario.start, ground=ground or ground_parameters(),
                 water=water or water_parameters(), domain=scenario.initial_domain,
                 disturbance=profiles, drift=drift, terrain=terrain, **kwargs)


def make_pipeline(scenario: MissionScenario, guidance: str = 'flos', speed_law: str = 'asmibc',
                  yaw_law: str = 'asmibc', *, guidance_params: Optional[Mapping] = None,
                  speed_params: Optional[Mapping] = None,
                  yaw_params: Optional[Mapping] = None,
                  settings: Optional[Mapping[str, DomainSettings]] = None) -> OnboardPipeline:
    """
    Build the onboard pipeline for a mission scenario.

    Parameters
    ----------
    scenario : MissionScenario
        The mission (waypoints, look-ahead, acceptance radius, end mode, domain settings).
    guidance : str
        Guidance law name.
    speed_law : str
        Speed controller law name.
    yaw_law : str
        Yaw controller law name.
    guidance_params : mapping, optional
        The guidance law's own parameters.
    speed_params : mapping, optional
        Speed controller gains.
    yaw_params : mapping, optional
        Yaw controller gains.
    settings : mapping, optional
        Per-domain settings (default ``mission_settings(scenario)``).

    Returns
    -------
    OnboardPipeline
        In the scenario's starting domain.

    """
    return OnboardPipeline.build(
        scenario.waypoints, guidance, speed_law, yaw_law, domain=scenario.initial_domain,
        settings=settings or mission_settings(scenario), lookahead=scenario.lookahead,
        acceptance_radius=scenario.acceptance_radius, at_end=scenario.at_end,
        guidance_params=guidance_params, speed_params=speed_params, yaw_params=yaw_params)


def _steps(period: float, dt: float, name: str) -> int:
    n = int(round(period / dt))
    if n < 1 or abs(n * dt - period) > 1e-9 * max(1.0, period):
        raise ValueError(f'{name} ({period} s) must be a whole multiple of the plant step '
                         f'({dt} s)')
    return n


def run_mission(scenario: MissionScenario, guidance: str = 'flos', speed_law: str = 'asmibc',
                yaw_law: str = 'asmibc', *, control_period: Optional[float] = None,
                plant_dt: Optional[float] = None, log_period: Optional[float] = None,
                duration: Optional[float] = None, seed: Optional[int] = None,
                guidance_params: Optional[Mapping] = None,
                speed_params: Optional[Mapping] = None, yaw_params: Optional[Mapping] = None,
                settings: Optional[Mapping[str, DomainSettings]] = None,
                plant: Optional[Plant] = None, pipeline: Optional[OnboardPipeline] = None,
                stop_when_done: bool = False) -> RunLog:
    """
    Run a mission in closed loop and return its log.

    Parameters
    ----------
    scenario : MissionScenario
        The mission (start, waypoints, duration, disturbances, drifts, water, settings).
    guidance : str
        ``'flos'``, ``'los'``, ``'alos'`` or ``'elos'``.
    speed_law : str
        Speed controller law (``CONTROL_LAWS``).
    yaw_law : str
        Yaw controller law.
    control_period : float, optional
        Period of the onboard step [s] (default: the plant step; the ROS nodes run at
        100 Hz, 0.01). Must be a whole multiple of the plant step.
    plant_dt : float, optional
        RK4 step of the plant [s] (default: the scenario's dt, 1 ms).
    log_period : float, optional
        Logging period [s] (default: every control step); a multiple of the control period.
    duration : float, optional
        Simulated time [s] (default: the scenario's).
    seed : int, optional
        Seed of the random disturbances (default: the scenario's).
    guidance_params : mapping, optional
        The guidance law's own parameters.
    speed_params : mapping, optional
        Speed controller gains.
    yaw_params : mapping, optional
        Yaw controller gains.
    settings : mapping, optional
        Per-domain pipeline settings (default ``mission_settings(scenario)``).
    plant : Plant, optional
        A plant to use instead of ``make_plant(scenario, seed)``.
    pipeline : OnboardPipeline, optional
        A pipeline to use instead of ``make_pipeline(...)`` (the law names are then unused).
    stop_when_done : bool
        End the run at the first step after the last waypoint was reached.

    Returns
    -------
    RunLog
        Columns ``MISSION_COLUMNS``; ``meta`` with the laws, periods, seed, wall time and
        whether the mission was completed.

    """
    dt = scenario.dt if plant_dt is None else float(plant_dt)
    ctrl = dt if control_period is None else float(control_period)
    n_sub = _steps(ctrl, dt, 'control_period')
    log_every = 1 if log_period is None else _steps(log_period, ctrl, 'log_period')
    total = scenario.duration if duration is None else float(duration)
    n_ctrl = int(round(total / ctrl))
    plant = plant if plant is not None else make_plant(scenario, seed)
    pipe = pipeline if pipeline is not None else make_pipeline(
        scenario, guidance, speed_law, yaw_law, guidance_params=guidance_params,
        speed_params=speed_params, yaw_params=yaw_params, settings=settings)
    sc = pipe.speed_controller
    yc = pipe.yaw_controller
    # The onboard step is OnboardPipeline.step spelled out (the same three calls in the same
    # order, one method call less per step); a subclass with its own step keeps it.
    direct = type(pipe).step is OnboardPipeline.step
    pipe_step = pipe.step
    guidance_update = pipe.guidance.update
    speed_update = sc.update
    yaw_update = yc.update
    plant_step = plant.step
    odometry = plant.odometry
    # The log is preallocated; each logged step packs its row into it with one C call
    # (struct.pack_into converts the floats and bools exactly as numpy would).
    data = np.empty(((n_ctrl + log_every - 1) // log_every, len(MISSION_COLUMNS)))
    pack_row = _ROW.pack_into
    row_size = _ROW.size
    offset = 0
    completed_at = None
    # Only a terrain map (or someone calling plant.set_domain) changes the plant's domain.
    switches = plant.domain_switches
    domain = plant.domain
    water = domain == 'water'
    if domain != pipe.domain:
        pipe.set_domain(domain)
    g = pipe.output
    thrust = pipe.thrust
    torque = pipe.torque
    steps = 0
    wall0 = _time.perf_counter()
    try:
        for i in range(n_ctrl):
            x, y, psi, u, v, r = odometry()
            if plant.domain_switches != switches:
                switches = plant.domain_switches
                domain = plant.domain
                water = domain == 'water'
                if domain != pipe.domain:
                    pipe.set_domain(domain)
            if direct:
                g = guidance_update(x, y, psi, u, v, ctrl)
                thrust = speed_update(u, g.desired_speed, ctrl)
                torque = yaw_update(psi, r, g.desired_yaw, g.desired_yaw_rate, ctrl)
                steps += 1
            else:
                thrust, torque = pipe_step(x, y, psi, u, v, r, ctrl)
                g = pipe.output
            if n_sub == 1:
                s = plant_step(thrust, torque, dt)
            else:
                for _ in range(n_sub):
                    s = plant_step(thrust, torque, dt)
            if log_every == 1 or i % log_every == 0:
                pack_row(data, offset, i * ctrl, x, y, psi, u, v, r, g.desired_yaw,
                         g.desired_yaw_rate, g.desired_speed, g.cross_track_error,
                         g.along_track_error, g.path_angle, g.sideslip_estimate,
                         g.disturbance_estimate, g.cross_track_estimate, g.segment_index,
                         g.done, thrust, torque, plant.applied_thrust, plant.applied_torque,
                         plant.clipped, water, sc.bound, yc.bound, s[3], s[4])
                offset += row_size
            if g.done and completed_at is None:
                completed_at = i * ctrl
                if stop_when_done:
                    break
    finally:
        if direct and steps:
            pipe.output = g
            pipe.thrust = thrust
            pipe.torque = torque
            pipe.steps += steps
    wall = _time.perf_counter() - wall0
    meta = {
        'scenario': scenario.name, 'guidance': guidance, 'speed_law': speed_law,
        'yaw_law': yaw_law, 'plant_dt': dt, 'control_period': ctrl,
        'log_period': ctrl * log_every, 'duration': total,
        'seed': scenario.seed if seed is None else seed,
        'guidance_params': dict(guidance_params or {}),
        'speed_params': dict(speed_params or {}), 'yaw_params': dict(yaw_params or {}),
        'completed': completed_at is not None, 'completed_at': completed_at,
        'wall_time': wall, 'plant_time': plant.time, 'clip_count': plant.clip_count,
        'domain_switches': plant.domain_switches,
    }
    return RunLog(MISSION_COLUMNS, data[:offset // row_size], meta)


# -- single-channel control scenarios --------------------------------------------------------

#: Parameters of the ideal second-order plant (x2' = g u + d): no coupling, no damping.
def _ideal_parameters(input_gain: float) -> ModelParameters:
    return ModelParameters(m1=1.0, m2=1.0, m3=1.0 / input_gain, k1=0.0, k2=0.0, k3=0.0,
                           domain='ground')


def _phase_profile(scenario: ControlScenario, seed) -> DisturbanceProfile:
    """One disturbance channel: the phases' disturbances, each windowed to its phase."""
    terms = []
    phases = scenario.phases
    for i, p in enumerate(phases):
        end = phases[i + 1].start_time if i + 1 < len(phases) else math.inf
        terms.append(p.disturbance.build(f'{scenario.name}/{seed}/{i}', p.start_time, end))
    channel = terms[0] if len(terms) == 1 else SumDisturbance(terms)
    if scenario.channel == 'speed':
        return DisturbanceProfile(u=channel)
    return DisturbanceProfile(r=channel)


def run_control(scenario: ControlScenario, law: str, params: Optional[Mapping] = None, *,
                seed: Optional[int] = None, limits: Optional[DriveLimits] = None,
                max_input: Optional[float] = None, nominal_mass: float = 6.5,
                nominal_inertia: float = 0.108) -> RunLog:
    """
    Run a single-channel control scenario with one controller and return its log.

    Parameters
    ----------
    scenario : ControlScenario
        ``second_order``, ``speed``, ``yaw_ground``, ``yaw_water`` or one of the user's own.
    law : str
        A name of ``cdr_control.control.CONTROL_LAWS``.
    params : mapping, optional
        The controller's gains (keywords of the factory).
    seed : int, optional
        Seed of the random disturbances (default: the scenario's).
    limits : DriveLimits, optional
        Drive limits of the robot scenarios (default: rated ground limits in both domains).
    max_input : float, optional
        Saturation of the second-order controller's input (default: the factory's).
    nominal_mass : float
        The mass the speed controller assumes [kg].
    nominal_inertia : float
        The inertia the yaw controller assumes [kg m^2].

    Returns
    -------
    RunLog
        Columns ``CONTROL_COLUMNS``; ``meta`` with the scenario, law, gains and wall time.

    """
    seed = scenario.seed if seed is None else seed
    dt = scenario.dt
    phases = scenario.phases
    first = phases[0]
    profile = _phase_profile(scenario, seed)
    params = dict(params or {})
    channel = scenario.channel
    lim = limits if limits is not None else ground_drive_limits()
    if channel == 'second_order':
        ideal = _ideal_parameters(scenario.input_gain)
        plant = Plant(ground=ideal, water=ideal, domain='ground', disturbance=profile,
                      limits=DriveLimits(motor_torque=1e9),
                      state=(0.0, 0.0, scenario.initial_state[0], 0.0, 0.0,
                             scenario.initial_state[1]))
        kwargs = {} if max_input is None else {'max_input': max_input}
        ctrl = make_second_order_controller(law, input_gain=scenario.input_gain,
                                            state_bound=first.bound, **kwargs, **params)
    elif channel == 'speed':
        plant = Plant(ground=ground_parameters(), water=water_parameters(damping=False),
                      domain=_robot_domain(first.domain), disturbance=profile, limits=lim,
                      state=(0.0, 0.0, 0.0, scenario.initial_state[0], 0.0, 0.0))
        ctrl = make_speed_controller(law, mass=nominal_mass, speed_bound=first.bound,
                                     max_thrust=lim.max_thrust, **params)
    else:
        plant = Plant(ground=ground_parameters(), water=water_parameters(damping=False),
                      domain=_robot_domain(first.domain), disturbance=profile, limits=lim,
                      state=(0.0, 0.0, scenario.initial_state[0], 0.0, 0.0,
                             scenario.initial_state[1]))
        ctrl = make_yaw_controller(law, inertia=nominal_inertia, yaw_rate_bound=first.bound,
                                   max_torque=lim.max_torque, **params)
    n = int(round(scenario.duration / dt))
    starts = [p.start_time for p in phases]
    k = 0
    phase = first
    rows = []
    append = rows.append
    update = ctrl.update
    diagnostics = ctrl.diagnostics
    step = plant.step
    nan = math.nan
    wall0 = _time.perf_counter()
    for i in range(n):
        t = i * dt
        while k + 1 < len(phases) and t + 1e-9 >= starts[k + 1]:
            k += 1
            phase = phases[k]
            if channel != 'second_order':
                plant.set_domain(_robot_domain(phase.domain))
            if phase.bound != ctrl.bound_target:
                ctrl.set_bound(phase.bound)
        _, _, psi, u, _, r = plant.state
        sp = phase.setpoint
        if channel == 'speed':
            cmd = update(u, sp, dt)
            out, state, err = u, u, u - sp
        elif channel == 'yaw':
            cmd = update(psi, r, sp, 0.0, dt)
            out, state, err = psi, r, ssa(psi - sp)
        else:
            cmd = update(psi, r, sp, 0.0, dt)
            out, state, err = psi, r, psi - sp
        d = diagnostics()
        dist = plant.disturbance()
        if channel == 'speed':
            step(cmd, 0.0, dt)
            applied = plant.applied_thrust
            dval = dist[0]
            alpha = nan
        else:
            step(0.0, cmd, dt)
            applied = plant.applied_torque
            dval = dist[2]
            alpha = d.get('virtual_control', d.get('alpha', nan))
        append((t, out, state, sp, err, phase.bound, d['bound'], cmd, applied, dval,
                d['disturbance_estimate'], d['sliding_gain'], alpha))
    wall = _time.perf_counter() - wall0
    meta = {'scenario': scenario.name, 'channel': channel, 'law': law, 'params': params,
            'seed': seed, 'dt': dt, 'duration': scenario.duration, 'wall_time': wall,
            'max_output': ctrl.max_output}
    return RunLog(CONTROL_COLUMNS, _to_array(rows, len(CONTROL_COLUMNS)), meta)


#: One row of a mission log as ``run_mission`` packs it (native doubles, MISSION_COLUMNS).
_ROW = struct.Struct(f'{len(MISSION_COLUMNS)}d')


def _to_array(rows, width: int) -> np.ndarray:
    """Return logged rows (tuples of floats and bools) as an (n, width) float array."""
    return np.fromiter(chain.from_iterable(rows), dtype=float,
                       count=len(rows) * width).reshape(-1, width)


def _robot_domain(domain: str) -> str:
    return 'ground' if domain == 'ideal' else domain
