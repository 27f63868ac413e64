"""The test rig of the paper (section 5, Fig. 7-8): an asynchronous motor with the stand
flywheel (``J_Drive``) under a PI speed controller with a low-pass filter in the speed
feedback, an elastic and damped coupling (safety clutch and torque sensor) to the planet
carrier, and the mechanism with backlash in the tooth engagement of planet and center gear
(the planet has its own degree of freedom). The equations are in ``kdf_sim.rig.core``.

Signals as measured on the rig: torque-sensor torque, rod force, carrier angle, stand
flywheel acceleration (and, for completeness, the other states)."""
import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace

import numpy as np

from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError, finite, in_range, positive
from kdf_sim.models.designs import Design
from kdf_sim.rig import core


def rig_design() -> Design:
    """Mechanism of the rig: the 3-cylinder design (planet ratio 1.5, tuned to the 1.5th
    order) with eccentricity travel to 6 mm (the paper validates at 4 mm), as the built-in
    project ``i3_1l0_turbo`` gives it (read when first asked: the projects' schema reads this
    module)."""
    from kdf_sim.project.builtins import load_project
    return load_project('i3_1l0_turbo').rig().design


# Parameters a fit may change, with their physical bounds (SI).
BOUNDS = {
    'coupling_stiffness': (1e3, 1e6), 'coupling_damping': (0.0, 200.0), 'backlash': (0.0, 1e-3),
    'mesh_stiffness': (1e6, 1e9), 'mesh_damping': (0.0, 1e4), 'carrier_friction': (0.0, 50.0),
    'carrier_damping': (0.0, 1.0), 'flywheel_damping': (0.0, 5.0), 'filter_cutoff': (0.1, 200.0),
    'speed_kp': (0.0, 1e4), 'speed_ki': (0.0, 1e5), 'drive_inertia': (0.1, 100.0),
    'carrier_inertia': (1e-4, 1.0),
}
# The bounds of the other parameters (a motor, a regularisation, an angle): beyond them a value
# is a mistake of units, not a rig (the lower bounds of the first two are open).
LIMITS = {'torque_limit': (0.0, 1e5), 'slip_speed': (0.0, 100.0), 'drive_damping': (0.0, 100.0),
          'phase': (-2 * math.pi, 2 * math.pi)}
# Integrator steps (s): the finest that still finishes, the coarsest that can resolve anything.
STEP_RANGE = (1e-7, 1e-3)


@dataclass(frozen=True)
class RigParameters:
    """Everything of the rig (SI). Defaults reproduce the paper's facts: the mechanism tuned to
    the 1.5th order, the first rig eigenfrequency near 55 Hz (met by the 3rd order at about
    1100 rpm), a torque trace at 600 rpm and e = 4 mm of the kind of Fig. 9(a)."""
    drive_inertia: float = 10.45        # kg m^2: stand flywheel 10.2 and the motor's rotor
    drive_damping: float = 0.01         # N m s/rad: drive bearings, to ground
    speed_kp: float = 66.0              # N m s/rad: PI speed controller (about 1 Hz bandwidth)
    speed_ki: float = 80.0              # N m/rad
    torque_limit: float = 400.0         # N m: motor (converter) limit
    filter_cutoff: float = 10.0         # Hz: first-order low-pass in the speed feedback
    # Safety clutch and torque sensor in series (first mode 55 Hz).
    coupling_stiffness: float = 1.37e4  # N m/rad
    coupling_damping: float = 2.0       # N m s/rad
    carrier_inertia: float = 0.03       # kg m^2: carrier hub, flange of the torque sensor
    # Along the pitch line, the planet bearing's compliance included.
    mesh_stiffness: float = 2.0e7       # N/m
    mesh_damping: float = 150.0         # N s/m
    backlash: float = 8.0e-5            # m: total play along the pitch line
    carrier_damping: float = 0.005      # N m s/rad: carrier bearings and seals, to ground
    carrier_friction: float = 2.0       # N m: Coulomb drag of the carrier bearings
    slip_speed: float = 0.1             # rad/s: regularisation of the Coulomb drag
    flywheel_damping: float = 0.2       # N m s/rad: flywheel bearing on the carrier hub
    eccentricity: float = 0.004         # m
    phase: float = 0.0                  # rad: center gear turned by beta
    design: Design = field(default_factory=rig_design)

    def __post_init__(self):
        for f in fields(self):
            if f.name in ('design', 'phase'):
                continue
            value = getattr(self, f.name)
            if f.name in BOUNDS:
                low, high = BOUNDS[f.name]
                in_range(f'rig.{f.name}', value, low, high)
            elif f.name == 'eccentricity':
                in_range('rig.eccentricity', value, 0.0, self.design.eccentricity_max, 'm')
            elif f.name in LIMITS:
                low, high = LIMITS[f.name]
                in_range(f'rig.{f.name}', value, low, high, low_open=f.name != 'drive_damping')
            else:
                positive(f'rig.{f.name}', value)
        in_range('rig.phase', self.phase, *LIMITS['phase'], 'rad')

    def with_values(self, **values: float | Design) -> 'RigParameters':
        """A copy with some fields changed (names as the fields); InputError for others."""
        unknown = set(values) - {f.name for f in fields(self)}
        if unknown:
            allowed = ', '.join(f.name for f in fields(self))
            raise InputError(f'rig.{sorted(unknown)[0]}',
                             f'is not a rig parameter (allowed: {allowed})')
        return replace(self, **values)

    def vector(self) -> np.ndarray:
        """The parameter vector of ``kdf_sim.rig.core`` (set-point entries 0)."""
        g, m = self.design.geometry, self.design.masses
        p = np.zeros(core.PARAMETERS)
        p[core.J_DRIVE] = self.drive_inertia
        p[core.DRIVE_DAMPING] = self.drive_damping
        p[core.KP], p[core.KI] = self.speed_kp, self.speed_ki
        p[core.TORQUE_LIMIT] = self.torque_limit
        p[core.FILTER_HZ] = self.filter_cutoff
        p[core.K_COUPLING], p[core.D_COUPLING] = self.coupling_stiffness, self.coupling_damping
        p[core.J_CARRIER] = (self.carrier_inertia + m.counterweight_inertia
                             + m.planet_mass * g.carrier ** 2)
        p[core.I_PLANET] = m.planet_inertia
        p[core.M_PIN], p[core.I_FLYWHEEL] = m.pin_mass, m.flywheel
        p[core.M_ROD], p[core.I_ROD], p[core.ROD_CENTRE] = m.rod_mass, m.rod_inertia, m.rod_centre
        p[core.R_PG], p[core.ARM] = g.r_pg, g.carrier
        p[core.CRANK], p[core.ROD], p[core.BRANCH] = g.crank_radius, g.rod_length, g.branch
        p[core.ECCENTRICITY] = self.eccentricity
        p[core.MESH_OFFSET] = g.r_cg * self.phase
        p[core.MESH_K], p[core.MESH_D] = self.mesh_stiffness, self.mesh_damping
        p[core.BACKLASH] = self.backlash
        p[core.CARRIER_DAMPING] = self.carrier_damping
        p[core.CARRIER_FRICTION] = self.carrier_friction
        p[core.SLIP_SPEED] = self.slip_speed
        p[core.FLYWHEEL_DAMPING] = self.flywheel_damping
        return p

    def start_state(self, speed: float) -> np.ndarray:
        """State turning rigidly at ``speed`` (rad/s), carrier at angle 0, mesh in the middle of
        its play, the coupling twisted by the mean drag and the controller carrying it."""
        g = self.design.geometry
        drag = self.drive_damping * speed
        carrier_drag = (self.carrier_damping * speed
                        + self.carrier_friction * speed / np.hypot(speed, self.slip_speed))
        y = np.zeros(core.STATE)
        y[core.PHI] = 0.0
        y[core.THETA] = carrier_drag / self.coupling_stiffness
        y[core.PLANET] = -g.ratio * self.phase  # vartheta = phi + i (phi - beta)
        y[core.W_THETA] = y[core.W_PHI] = speed
        y[core.W_PLANET] = (1.0 + g.ratio) * speed
        y[core.FILTERED] = speed
        y[core.INTEGRAL] = drag + carrier_drag
        return y


_DEFAULTS = {}


def __getattr__(name: str) -> object:
    # DEFAULT_RIG and RIG_DESIGN come from the built-in project, read at first use.
    if name in ('DEFAULT_RIG', 'RIG_DESIGN'):
        if not _DEFAULTS:
            _DEFAULTS['RIG_DESIGN'] = rig_design()
            _DEFAULTS['DEFAULT_RIG'] = RigParameters(design=_DEFAULTS['RIG_DESIGN'])
        return _DEFAULTS[name]
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')

SIGNALS = ('torque_sensor', 'rod_force', 'carrier_angle', 'carrier_speed', 'stand_acceleration',
           'stand_angle', 'stand_speed', 'flywheel_angle', 'flywheel_speed', 'motor_torque',
           'mesh_deflection', 'planet_angle', 'speed_setpoint', 'mesh_force', 'planet_speed')
# Sensor noise (one standard deviation) with noise on: torque sensor (N m), rod force (N),
# stand acceleration (rad/s^2).
NOISE = {'torque_sensor': 0.3, 'rod_force': 15.0, 'stand_acceleration': 0.2}

STEP = 5.0e-5  # s: resolves the tooth contact (its mode near 850 Hz); README: convergence


@dataclass
class SpeedSchedule:
    """Speed set-point (rad/s) piecewise linear in time (s): ``time`` and ``speed_rpm``
    breakpoints; before the first and after the last the end values hold."""
    time: list[float]
    speed_rpm: list[float]

    def __post_init__(self):
        if len(self.time) != len(self.speed_rpm) or not self.time:
            raise InputError('schedule',
                             'time and speed_rpm need the same number of entries (at least 1)')
        for i, t in enumerate(self.time):
            finite(f'schedule.time[{i}]', t)
            if i and t < self.time[i - 1]:
                raise InputError(f'schedule.time[{i}]',
                                 f'must not decrease, got {t:g} s after {self.time[i - 1]:g}')
        for i, n in enumerate(self.speed_rpm):
            in_range(f'schedule.speed_rpm[{i}]', n, 30.0, 6000.0, 'rpm')

    @classmethod
    def ramp(cls, start_rpm: float, stop_rpm: float, duration: float,
             hold: float = 0.0) -> 'SpeedSchedule':
        """``hold`` s at ``start_rpm``, then a linear ramp to ``stop_rpm`` over ``duration`` s."""
        return cls([0.0, hold, hold + duration], [start_rpm, start_rpm, stop_rpm])

    def speed(self, t: float) -> float:
        """Set-point (rad/s) at time ``t`` (s)."""
        return float(np.interp(t, self.time, self.speed_rpm)) * RPM

    def slope(self, t: float) -> float:
        """d speed / dt (rad/s^2) of the segment that holds ``t`` (0 outside)."""
        i = bisect.bisect_right(self.time, t)
        if i == 0 or i >= len(self.time) or self.time[i] == self.time[i - 1]:
            return 0.0
        rise = (self.speed_rpm[i] - self.speed_rpm[i - 1]) * RPM
        return rise / (self.time[i] - self.time[i - 1])

    def breaks(self) -> list[float]:
        """The breakpoint times (s), each once, in order."""
        return sorted(set(self.time))


class Diverged(InputError):
    """The integration ran away: the step too large for the stiffest mode of these parameters
    (the tooth contact's near 850 Hz with the built-in ones), or parameters that drive the model
    to infinity. ``time`` is the rig time (s, the settling negative), ``step`` the step (s)."""

    def __init__(self, time: float, step: float):
        super().__init__('step', f'the rig model diverged at t = {time:.4g} s with a step of '
                                 f'{step:.3g} s (too large for these parameters)')
        self.time, self.step = time, step


class RigRun:
    """A run of the rig model: ``advance(n)`` integrates ``n`` sample periods and returns the
    signals sampled at their ends (dict of arrays, time first). The first ``settle`` s (the
    start transient: the play closing, the controller finding its torque) are run first and
    not returned; sample times count from the end of the settling. The step is the largest
    whole fraction of the sample period not above ``step``. A run that diverges raises
    ``Diverged``; the work is done in pieces of at most 0.1 s, so that Ctrl-C is taken between
    them."""

    def __init__(self, rig: RigParameters, schedule: SpeedSchedule, sample_rate: float = 10_000.0,
                 step: float = STEP, settle: float = 1.0):
        self.rig = rig
        self.schedule = schedule
        self.sample_rate = in_range('sample_rate', sample_rate, 10.0, 1e6, 'Hz')
        in_range('step', step, *STEP_RANGE, 's')
        # Whole steps a sample period, the step at most the one asked (to the rounding of a rate).
        self.every = max(1, math.ceil(1.0 / (self.sample_rate * step) - 1e-6))
        self.step = 1.0 / (self.sample_rate * self.every)
        self.p = rig.vector()
        self.breaks = np.array(schedule.breaks())
        self.y = rig.start_state(schedule.speed(0.0))
        self.sample = 0
        settle = in_range('settle', settle, 0.0, 1e3, 's')
        # The settling runs at the schedule's first set-point; sample times start after it.
        self.p[core.REF_SPEED] = schedule.speed(0.0)
        self.p[core.REF_SLOPE], self.p[core.REF_TIME] = 0.0, 0.0
        steps, piece = int(round(settle / self.step)), max(1, int(0.1 / self.step))
        for done in range(0, steps, piece):
            self._checked(done * self.step - settle, core.integrate, self.p, self.y, self.step,
                          min(piece, steps - done))
        self.y[core.TIME] = 0.0

    def _checked(self, time: float, work: Callable, *args: object) -> None:
        """``work(*args)``, a compiled integration of ``self.y`` from rig time ``time`` (s);
        Diverged if the state leaves the finite numbers (or the compiled code divides by zero
        on the way)."""
        try:
            work(*args)
        except ZeroDivisionError:
            raise Diverged(time, self.step) from None
        if not np.isfinite(self.y).all():
            raise Diverged(time, self.step)

    def advance(self, samples: int) -> dict[str, np.ndarray]:
        """The signals (SI) of the next ``samples`` sample periods, by name, ``time`` (s)
        first."""
        rows = np.empty((samples, core.OUTPUTS))
        done = 0
        while done < samples:
            t0 = self.sample / self.sample_rate
            # Within one schedule segment the set-point is one line: up to its next break.
            i = int(np.searchsorted(self.breaks, t0 + 1e-12, side='right'))
            span = samples - done
            if i < self.breaks.size:
                left = int(np.ceil((self.breaks[i] - t0) * self.sample_rate - 1e-9))
                span = max(1, min(span, left))
            self.p[core.REF_SPEED] = self.schedule.speed(t0)
            self.p[core.REF_SLOPE] = self.schedule.slope(t0)
            self.p[core.REF_TIME] = t0
            self._checked(t0, core.record, self.p, self.y, self.step, self.every, span,
                          rows[done:done + span])
            done += span
            self.sample += span
        if not np.isfinite(rows).all():  # a finite state the mechanism cannot measure
            raise Diverged((self.sample - samples) / self.sample_rate, self.step)
        signals = {'time': (np.arange(self.sample - samples, self.sample) + 1) / self.sample_rate}
        signals.update({name: rows[:, i] for i, name in enumerate(SIGNALS)})
        return signals


def simulate(rig: RigParameters, schedule: SpeedSchedule, duration: float,
             sample_rate: float = 10_000.0, step: float = STEP, settle: float = 1.0,
             noise: bool = False, seed: int = 0,
             progress: Callable[[float, float], None] | None = None) -> dict[str, np.ndarray]:
    """The signals of a whole run of ``duration`` s (after ``settle``), with sensor noise
    (``NOISE``) if asked; ``progress(done s, total s)``."""
    run = RigRun(rig, schedule, sample_rate, step, settle)
    seconds = in_range('duration', duration, 0.0, 1e5, 's', low_open=True)
    total = int(round(seconds * run.sample_rate))
    parts = []
    chunk = max(1, int(run.sample_rate // 10))
    while run.sample < total:
        parts.append(run.advance(min(chunk, total - run.sample)))
        if progress:
            progress(run.sample / run.sample_rate, duration)
    signals = {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}
    if noise:
        add_noise(signals, np.random.default_rng(seed))
    return signals


def add_noise(signals: dict[str, np.ndarray], rng: np.random.Generator) -> None:
    """Adds the sensor noise of ``NOISE`` (normal, drawn from ``rng``) to ``signals``."""
    for name, sd in NOISE.items():
        signals[name] = signals[name] + rng.normal(0.0, sd, signals[name].shape)


@dataclass
class RigModes:
    """Oscillatory modes of the rig linearised about a speed: natural frequencies (Hz),
    damping ratios, and shapes (amplitudes of drive, carrier and planet angles, the largest 1)."""
    speed_rpm: float
    eigenfrequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    shapes: np.ndarray

    @property
    def coupling_hz(self) -> float:
        """The first mode in which drive and carrier swing against each other (the coupling's,
        55 Hz built in), passing over a slow mode of the speed controller that oscillates at
        high speeds; NaN if there is none."""
        for frequency, shape in zip(self.eigenfrequencies_hz, self.shapes.T, strict=True):
            if shape[0] * shape[1] < 0:
                return float(frequency)
        return float(self.eigenfrequencies_hz[0]) if self.eigenfrequencies_hz.size else math.nan


LINEAR_STATES = (core.THETA, core.PHI, core.PLANET, core.W_THETA, core.W_PHI, core.W_PLANET,
                 core.FILTERED, core.INTEGRAL)


def rig_modes(rig: RigParameters, speed_rpm: float, configurations: int = 12) -> RigModes:
    """Modes of the rig linearised about steady rotation at ``speed_rpm`` with the tooth contact
    closed on one flank (a loaded mesh: its contact stiffness acts), including the speed
    controller and its filter. The mechanism's inertia depends on its angle: the mass matrix
    is averaged over ``configurations`` positions over the mechanism's period, and so are the
    generalised forces' derivatives (by central differences) - the mean of the inverse of a
    mass matrix that nearly loses rank along the planet would not be the mean inertia."""
    speed = in_range('speed_rpm', speed_rpm, 30.0, 6000.0, 'rpm') * RPM
    g = rig.design.geometry
    p = rig.vector()
    p[core.REF_SPEED], p[core.REF_SLOPE], p[core.REF_TIME] = speed, 0.0, 0.0
    states = list(LINEAR_STATES)
    n = len(states)
    mass = np.zeros((3, 3))
    forces = np.zeros((n, n))  # rows: d/dt of the states, the accelerations times their inertia
    plus_rates, minus_rates = np.empty(core.STATE), np.empty(core.STATE)
    for j in range(configurations):
        y = rig.start_state(speed)
        y[core.PHI] = 2 * np.pi / g.ratio * j / configurations
        # On the driving flank, 1 um into the contact.
        y[core.PLANET] = (y[core.PHI] * (1 + g.ratio) - g.ratio * rig.phase
                          + (0.5 * rig.backlash + 1e-6) / g.r_pg)
        m11, m12, m22 = core.mechanism(p, y[core.PHI], y[core.PLANET], y[core.W_PHI],
                                       y[core.W_PLANET])[:3]
        local = np.array([[rig.drive_inertia, 0.0, 0.0], [0.0, m11, m12], [0.0, m12, m22]])
        mass += local
        for col, state in enumerate(states):
            h = 1e-9 if state in (core.THETA, core.PHI, core.PLANET) else 1e-6
            plus, minus = y.copy(), y.copy()
            plus[state] += h
            minus[state] -= h
            core.derivatives(p, plus, plus_rates)
            core.derivatives(p, minus, minus_rates)
            column = (plus_rates[states] - minus_rates[states]) / (2 * h)
            column[3:6] = local @ column[3:6]
            forces[:, col] += column
    mass /= configurations
    forces /= configurations
    forces[3:6] = np.linalg.solve(mass, forces[3:6])
    values, vectors = np.linalg.eig(forces)
    oscillating = values.imag > 1e-6 * np.abs(values).max()
    values, vectors = values[oscillating], vectors[:, oscillating]
    order = np.argsort(np.abs(values))
    values, vectors = values[order], vectors[:, order]
    shapes = vectors[:3]
    shapes = shapes / shapes[np.argmax(np.abs(shapes), axis=0), np.arange(shapes.shape[1])]
    return RigModes(speed_rpm=float(speed_rpm), eigenfrequencies_hz=np.abs(values) / (2 * np.pi),
                    damping_ratios=-values.real / np.abs(values), shapes=shapes.real)
