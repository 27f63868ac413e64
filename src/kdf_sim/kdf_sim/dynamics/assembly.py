"""Assembly of a torsional model from parts, integrated by the compiled core ``torsion``.

``Assembly`` collects degrees of freedom, springs, variable inertias, torque tables and a
load; ``build()`` gives a ``Model`` that owns the state and advances it. Engines and the
KDF mechanism are attached by ``attach_engine`` and ``attach_kdf``."""
import math
from dataclasses import dataclass

import numpy as np

from kdf_sim.common.units import CYCLE
from kdf_sim.common.validation import InputError, in_range, positive
from kdf_sim.dynamics import torsion
from kdf_sim.models.engine import HarmonicTorque, SliderCrankEngine
from kdf_sim.models.mechanism import dynamics

GRID = 1024  # points over 2 pi of the variable-inertia tables
BLEND = 17  # eccentricities tabulated between 0 and e_max for the KDF


@dataclass
class Spring:
    """A torsional spring between two degrees of freedom (``downstream`` None: the ground),
    first-stage stiffness ``stiffness`` (N m/rad) up to ``angle1`` (rad), then ``stiffness2``;
    an end stop of stiffness ``stop_stiffness`` beyond ``stop`` (rad); viscous ``damping``
    (N m s/rad) and Coulomb ``friction`` (N m) regularised over ``slip`` (rad/s)."""
    name: str
    upstream: int
    downstream: int
    stiffness: float
    damping: float = 0.0
    angle1: float = math.inf
    stiffness2: float = 0.0
    stop: float = math.inf
    stop_stiffness: float = 0.0
    friction: float = 0.0
    slip: float = 0.05

    def row(self):
        row = np.zeros(8)
        row[[torsion.K1, torsion.ANGLE1, torsion.K2, torsion.STOP, torsion.K_STOP, torsion.DAMPING,
             torsion.FRICTION, torsion.SLIP]] = [self.stiffness, min(self.angle1, 1e9), self.stiffness2,
                                                 min(self.stop, 1e9), self.stop_stiffness, self.damping,
                                                 self.friction, self.slip]
        return row

    def twist(self, torque):
        """Static twist (rad) that carries ``torque`` (N m), friction aside."""
        row = self.row()
        low, high = -10.0, 10.0
        for _ in range(100):
            mid = 0.5 * (low + high)
            if torsion.spring_torque(row, mid, 0.0)[0] < torque:
                low = mid
            else:
                high = mid
        return 0.5 * (low + high)


class Assembly:
    def __init__(self):
        self.names, self.inertia, self.damping = [], [], []
        self.springs = []
        self.variable = []  # (node, ratio, offset, values (blend, GRID), slopes (blend, GRID), name)
        self.tables = []  # (node, offset, tables (coefficients, count))
        self.pendulums = []  # (rotor node, pendulum node, [mass, pivot radius, length, damping])
        self.load = (torsion.LOAD_NONE, 0, np.zeros(4))
        self.excitation = None
        self.kdf = None

    def node(self, name, inertia, damping=0.0, massless=False):
        """A degree of freedom; ``massless`` for one whose inertia comes from an element
        (a pendulum's relative angle)."""
        if not massless:
            positive(f'{name}.inertia', inertia, 'kg m^2')
        in_range(f'{name}.damping', damping, 0.0, 1e6)
        self.names.append(name)
        self.inertia.append(float(inertia))
        self.damping.append(float(damping))
        return len(self.names) - 1

    def spring(self, name, upstream, downstream, stiffness, **options):
        positive(f'{name}.stiffness', stiffness, 'N m/rad')
        self.springs.append(Spring(name, upstream, -1 if downstream is None else downstream, stiffness, **options))
        return self.springs[-1]

    def pendulum(self, name, rotor, mass, radius, length, damping=0.0):
        """A centrifugal pendulum absorber on ``rotor``: point ``mass`` (kg) on a pendulum of
        ``length`` (m) pivoted at ``radius`` (m); tuned to the order sqrt(radius / length).
        Adds the pendulum's relative angle as a degree of freedom."""
        positive(f'{name}.mass', mass, 'kg')
        positive(f'{name}.radius', radius, 'm')
        positive(f'{name}.length', length, 'm')
        in_range(f'{name}.damping', damping, 0.0, 1e3)
        node = self.node(name, 0.0, massless=True)
        self.pendulums.append((rotor, node, [float(mass), float(radius), float(length), float(damping)]))
        return node

    def variable_inertia(self, node, ratio, values, slopes, offset=0.0, name=''):
        """``values`` and ``slopes`` (dJ/du) over 2 pi on GRID points; rows of a 2-d array
        are a bank to blend between (``Model.blend``)."""
        values, slopes = np.atleast_2d(values), np.atleast_2d(slopes)
        self.variable.append((node, float(ratio), float(offset), values, slopes, name))
        return len(self.variable) - 1

    def torque_table(self, node, offset, tables):
        """Torque over the cycle (4 pi) on a uniform grid; rows of a 2-d array are combined
        with the excitation's coefficients at the operating point."""
        self.tables.append((node, float(offset), np.atleast_2d(tables)))

    def total_inertia(self):
        """Sum of all inertias, the variable ones at their mean (kg m^2)."""
        return sum(self.inertia) + sum(float(v[3][0].mean()) for v in self.variable)

    def dyno(self, node, inertia_hint, bandwidth=1.0):
        """A dynamometer on ``node`` holding the reference speed: PI with feed-forward of the
        mean torque, crossover at ``bandwidth`` (Hz) for the inertia it moves."""
        gain = inertia_hint * 2 * math.pi * bandwidth
        self.load = (torsion.LOAD_DYNO, node, np.array([0.0, 0.0, gain, gain * 2 * math.pi * bandwidth / 4]))

    def road(self, node, rolling, aero):
        """Road load ``rolling + aero qdot^2`` (N m, N m s^2/rad^2) on ``node``."""
        self.load = (torsion.LOAD_ROAD, node, np.array([float(rolling), float(aero), 0.0, 0.0]))

    def build(self):
        return Model(self)


class Model:
    """A built torsional model: its state, inputs and integration."""

    def __init__(self, a):
        self.names = tuple(a.names)
        self.n = len(self.names)
        self.inertia = np.array(a.inertia)
        self.damping = np.array(a.damping)
        self.springs = list(a.springs)
        self.sp_i = np.array([s.upstream for s in a.springs], dtype=np.int64)
        self.sp_j = np.array([s.downstream for s in a.springs], dtype=np.int64)
        self.sp_par = np.array([s.row() for s in a.springs]).reshape(len(a.springs), 8)
        self.vi_node = np.array([v[0] for v in a.variable], dtype=np.int64)
        self.vi_ratio = np.array([v[1] for v in a.variable])
        self.vi_offset = np.array([v[2] for v in a.variable])
        self.vi_banks = [(v[3], v[4]) for v in a.variable]
        self.vi_values = np.array([v[3][0] for v in a.variable]).reshape(len(a.variable), GRID)
        self.vi_slopes = np.array([v[4][0] for v in a.variable]).reshape(len(a.variable), GRID)
        size = max([t[2].shape[1] for t in a.tables], default=2)
        self.tt_node = np.array([t[0] for t in a.tables], dtype=np.int64)
        self.tt_offset = np.array([t[1] for t in a.tables])
        self.tt_parts = [t[2] for t in a.tables]
        self.tt_tables = np.zeros((len(a.tables), size))
        self.pd_rotor = np.array([p[0] for p in a.pendulums], dtype=np.int64)
        self.pd_dof = np.array([p[1] for p in a.pendulums], dtype=np.int64)
        self.pd_par = np.array([p[2] for p in a.pendulums]).reshape(len(a.pendulums), 4)
        self.load_mode, self.load_node, self.load_par = a.load[0], a.load[1], a.load[2].copy()
        self.excitation = a.excitation
        self.kdf = a.kdf
        self.y = np.zeros(2 * self.n + torsion.EXTRA)
        self.time = 0.0
        self.operating_speed = 0.0
        self.operating_load = 0.0
        self.excitation_gain = 1.0  # scales the engine's gas torque (an engine unlike its model)
        self._coefficients = None

    def _args(self):
        return (self.n, self.inertia, self.damping, self.vi_node, self.vi_ratio, self.vi_offset,
                self.vi_values, self.vi_slopes, self.tt_node, self.tt_offset, self.tt_tables,
                self.sp_i, self.sp_j, self.sp_par, self.pd_rotor, self.pd_dof, self.pd_par,
                self.load_mode, self.load_node, self.load_par)

    def blend(self, k, position):
        """Variable inertia ``k`` interpolated linearly in its bank at ``position`` (0 ..
        bank size - 1)."""
        values, slopes = self.vi_banks[k]
        lower = min(int(position), max(values.shape[0] - 2, 0))
        frac = position - lower if values.shape[0] > 1 else 0.0
        upper = min(lower + 1, values.shape[0] - 1)
        self.vi_values[k] = values[lower] + frac * (values[upper] - values[lower])
        self.vi_slopes[k] = slopes[lower] + frac * (slopes[upper] - slopes[lower])

    # Inputs.
    def set_operating_point(self, speed, load):
        """Engine speed (rad/s) for the excitation and the dyno's reference, and load (0..1)."""
        self.operating_speed, self.operating_load = speed, load
        if self.excitation is not None:
            coefficients = self.excitation_gain * np.asarray(self.excitation.coefficients(speed, load), dtype=float)
            if self._coefficients is None or not np.array_equal(coefficients, self._coefficients):
                self._coefficients = coefficients
                for k, parts in enumerate(self.tt_parts):
                    self.tt_tables[k] = coefficients @ parts
            if self.load_mode == torsion.LOAD_DYNO:
                self.load_par[0] = speed
                self.load_par[1] = self.excitation.mean_torque(speed, load)

    def set_actuators(self, eccentricity, phase):
        """KDF eccentricity (m) and phase (rad); held by a model without a KDF."""
        if self.kdf is not None:
            self.kdf.set(self, eccentricity, phase)

    # Integration.
    def start(self, speed):
        """All bodies at ``speed``, each spring twisted to carry the mean torque that flows
        through it: the mean of the torque tables on the nodes upstream of it (a chain or a
        tree fed from its upstream end; springs listed from upstream to downstream)."""
        self.y[:] = 0.0
        self.y[self.n:2 * self.n] = speed
        flowing = np.zeros(self.n)
        for k in range(self.tt_node.size):
            flowing[self.tt_node[k]] += float(np.mean(self.tt_tables[k]))
        for s in self.springs:
            if s.downstream >= 0:
                self.y[s.downstream] = self.y[s.upstream] - s.twist(flowing[s.upstream])
                flowing[s.downstream] += flowing[s.upstream]

    def advance(self, h, steps):
        torsion.integrate(self.y, h, steps, *self._args())
        self.time += h * steps

    def record(self, h, every, rows):
        samples = np.empty((rows, self.y.size))
        torsion.record(self.y, h, every, samples, *self._args())
        self.time += h * every * rows
        return samples

    def derivatives(self, y=None):
        out = np.empty(self.y.size)
        count = self.pd_rotor.size
        torsion.derivatives(self.y if y is None else y, out, *self._args(), np.empty(self.n), np.empty(self.n),
                            np.empty(count), np.empty(count), np.empty(count))
        return out

    # Energy.
    def kinetic_energy(self, y=None):
        y = self.y if y is None else y
        w = y[self.n:2 * self.n]
        mass = self.inertia.copy()
        for k in range(self.vi_node.size):
            mass[self.vi_node[k]] += self.variable_inertia(k, y)[0]
        energy = 0.5 * float(np.sum(mass * w * w))
        for rotor, v, (m, big, small, _) in zip(self.pd_rotor, self.pd_dof, self.pd_par):
            wt, wp = w[rotor], w[rotor] + w[v]
            energy += 0.5 * m * (big * big * wt * wt + small * small * wp * wp
                                 + 2 * big * small * wt * wp * math.cos(y[v]))
        return energy

    def potential_energy(self, y=None):
        y = self.y if y is None else y
        total = 0.0
        for k, s in enumerate(self.springs):
            delta = y[s.upstream] - (y[s.downstream] if s.downstream >= 0 else 0.0)
            total += torsion.spring_energy(self.sp_par[k], delta)
        return total

    def energy_accounts(self, y=None):
        """(work of the excitation, work of the load, energy dissipated) since the start (J)."""
        y = self.y if y is None else y
        e = 2 * self.n
        return y[e + torsion.WORK_TABLES], y[e + torsion.WORK_LOAD], y[e + torsion.DISSIPATED]

    def variable_inertia(self, k, y=None):
        """(J, dJ/dq) of variable inertia ``k`` in the state ``y``."""
        y = self.y if y is None else y
        u = self.vi_ratio[k] * y[self.vi_node[k]] - self.vi_offset[k]
        j, dj = torsion.hermite(self.vi_values[k], self.vi_slopes[k], u, 2 * math.pi)
        return j, dj * self.vi_ratio[k]

    def index(self, name):
        return self.names.index(name)


class Excitation:
    """The engine's torque tables and their coefficients at an operating point."""

    def __init__(self, engine, coefficients, mean_torque):
        self.engine = engine
        self.coefficients = coefficients
        self.mean_torque = mean_torque


def attach_engine(assembly, engine, nodes):
    """Adds the engine's torques: per cylinder its gas torque (a table over the cycle,
    linear in the pressure model's two coefficients) and its oscillating masses (a variable
    inertia ``m x'^2`` over the cylinder's angle) on ``nodes[cylinder - 1]``, one node per
    cylinder for a crankshaft chain. On a single node (a rigid crankshaft) the cylinders'
    tables are summed into one. A HarmonicTorque is one table on nodes[0], scaled by load."""
    if isinstance(engine, HarmonicTorque):
        alpha = np.linspace(0.0, CYCLE, 2880, endpoint=False)
        assembly.torque_table(nodes[0], 0.0, [engine.torque(alpha)])
        assembly.excitation = Excitation(engine, lambda speed, load: [load], engine.mean_torque)
        return
    if not isinstance(engine, SliderCrankEngine):
        raise InputError('engine', f'cannot attach a {type(engine).__name__}')
    if len(nodes) not in (1, engine.cylinders):
        raise InputError('engine', f'{engine.cylinders} cylinders on {len(nodes)} nodes: give 1 or one per cylinder')
    c = engine.cylinder
    model = engine.pressure_model
    alpha = model.alpha
    lever = c.area * c.stroke(alpha)[1]
    shape1, shape2 = model.shapes
    u = np.linspace(0.0, 2 * math.pi, GRID, endpoint=False)
    if len(nodes) == 1:
        # Sum over cylinders, each shifted by its firing angle (exact: evaluated, not shifted tables).
        angles = engine.cylinder_angles(alpha)
        parts = []
        for shape in (shape1, shape2, np.full_like(alpha, -engine.crankcase)):
            values = np.interp(angles, alpha, shape, period=CYCLE) if shape is not None else None
            parts.append(np.sum(values * c.area * c.stroke(angles)[1], axis=0))
        assembly.torque_table(nodes[0], 0.0, parts)
        _, du, ddu = c.stroke(np.mod(u[None, :] - engine.offsets[:, None], 2 * math.pi))
        assembly.variable_inertia(nodes[0], 1.0, np.sum(c.oscillating_mass * du * du, axis=0),
                                  np.sum(2 * c.oscillating_mass * du * ddu, axis=0), name='cylinders')
    else:
        _, du, ddu = c.stroke(u)
        for cylinder in range(engine.cylinders):
            offset = engine.offsets[cylinder]
            assembly.torque_table(nodes[cylinder], offset, [shape1 * lever, shape2 * lever, -engine.crankcase * lever])
            assembly.variable_inertia(nodes[cylinder], 1.0, c.oscillating_mass * du * du,
                                      2 * c.oscillating_mass * du * ddu, offset=offset, name=f'cylinder{cylinder + 1}')
    assembly.excitation = Excitation(engine, lambda speed, load: [*model.coefficients(speed, load), 1.0],
                                     engine.mean_torque)


class KdfAttachment:
    """The KDF mechanism as a variable inertia on the crankshaft: ``J(chi; e)`` tabulated
    over ``chi = i (phi - beta)`` for eccentricities 0 .. e_max and blended linearly in e.
    Kept beside it, for the outputs: ``psi - phi``, ``psi'``, ``psi''`` and the rod's lever
    ``u . D'`` over the same grid."""

    OUTPUTS = ('psi_minus_phi', 'dpsi', 'ddpsi', 'lever')

    def __init__(self, design, index, outputs):
        self.design = design
        self.index = index
        self.bank = outputs  # name -> (BLEND, GRID)
        self.current = {name: table[0].copy() for name, table in outputs.items()}
        self.eccentricity = 0.0
        self.phase = 0.0

    def set(self, model, eccentricity, phase):
        e_max = self.design.eccentricity_max
        eccentricity = min(max(eccentricity, 0.0), e_max)
        if eccentricity != self.eccentricity:
            position = eccentricity / e_max * (BLEND - 1)
            model.blend(self.index, position)
            lower = min(int(position), BLEND - 2)
            frac = position - lower
            for name, table in self.bank.items():
                self.current[name] = table[lower] + frac * (table[lower + 1] - table[lower])
        self.eccentricity = eccentricity
        self.phase = phase
        model.vi_offset[self.index] = self.design.geometry.ratio * phase

    def outputs(self, phi, speed, acceleration):
        """Flywheel angle and speed, and rod force (tension positive, N) at the crank angle
        ``phi`` (rad), speed and acceleration."""
        chi = self.design.geometry.ratio * (phi - self.phase)
        value = {name: torsion.linear(table, chi, 2 * math.pi) for name, table in self.current.items()}
        psi = phi + value['psi_minus_phi']
        psi_ddot = value['ddpsi'] * speed ** 2 + value['dpsi'] * acceleration
        force = -self.design.masses.flywheel * psi_ddot * value['dpsi'] / value['lever']
        return psi, value['dpsi'] * speed, force


def attach_kdf(assembly, design, node):
    ratio = design.geometry.ratio
    chi = np.linspace(0.0, 2 * math.pi, GRID, endpoint=False)
    values, slopes = [], []
    outputs = {name: [] for name in KdfAttachment.OUTPUTS}
    for e in np.linspace(0.0, design.eccentricity_max, BLEND):
        d = dynamics(design.geometry, design.masses, e, 0.0, chi / ratio)
        values.append(d.inertia)
        slopes.append(d.dinertia / ratio)  # dJ/dchi
        k = d.kinematics
        u = (k.d - k.c) / np.abs(k.d - k.c)
        outputs['psi_minus_phi'].append(k.psi - k.phi)
        outputs['dpsi'].append(k.dpsi)
        outputs['ddpsi'].append(k.ddpsi)
        outputs['lever'].append(np.real(np.conj(u) * k.dd))
    index = assembly.variable_inertia(node, ratio, np.array(values), np.array(slopes), name='kdf')
    assembly.kdf = KdfAttachment(design, index, {name: np.array(v) for name, v in outputs.items()})
    return assembly.kdf
