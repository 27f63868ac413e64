"""Assembly of a torsional model from parts, integrated by the compiled core ``torsion``.

``Assembly`` collects degrees of freedom, springs, variable inertias, torque tables and a
load; ``build()`` gives a ``Model`` that owns the state, advances it and reports the torques
in it. Engines and the KDF mechanism are attached by ``kdf_sim.dynamics.drivetrain``."""
import math
from dataclasses import dataclass

import numpy as np

from kdf_sim.common.validation import in_range, positive
from kdf_sim.dynamics import outputs, torsion

GRID = 1024  # points over 2 pi of the variable-inertia tables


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

    def row(self) -> np.ndarray:
        """The spring's parameter row of the compiled core (``torsion.K1`` ...)."""
        row = np.zeros(8)
        row[[torsion.K1, torsion.ANGLE1, torsion.K2, torsion.STOP, torsion.K_STOP,
             torsion.DAMPING, torsion.FRICTION, torsion.SLIP]] = [
            self.stiffness, min(self.angle1, 1e9), self.stiffness2, min(self.stop, 1e9),
            self.stop_stiffness, self.damping, self.friction, self.slip]
        return row

    def twist(self, torque: float) -> float:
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
    """The parts of a torsional model, collected one by one."""

    def __init__(self):
        self.names, self.inertia, self.damping = [], [], []
        self.springs = []
        # (node, ratio, offset, values (blend, GRID), slopes (blend, GRID), name)
        self.variable = []
        self.tables = []  # (node, offset, tables (coefficients, count))
        self.pendulums = []  # (rotor node, pendulum node, [mass, pivot radius, length, damping])
        self.load = (torsion.LOAD_NONE, 0, np.zeros(4))
        self.excitation = None
        self.kdf = None

    def node(self, name: str, inertia: float, damping: float = 0.0, massless: bool = False) -> int:
        """A degree of freedom; ``massless`` for one whose inertia comes from an element
        (a pendulum's relative angle)."""
        if not massless:
            positive(f'{name}.inertia', inertia, 'kg m^2')
        in_range(f'{name}.damping', damping, 0.0, 1e6)
        self.names.append(name)
        self.inertia.append(float(inertia))
        self.damping.append(float(damping))
        return len(self.names) - 1

    def spring(self, name: str, upstream: int, downstream: int | None, stiffness: float,
               **options: float) -> Spring:
        """A ``Spring`` (its ``options`` by name) from ``upstream`` to ``downstream`` (None:
        the ground)."""
        positive(f'{name}.stiffness', stiffness, 'N m/rad')
        self.springs.append(Spring(name, upstream, -1 if downstream is None else downstream,
                                   stiffness, **options))
        return self.springs[-1]

    def pendulum(self, name: str, rotor: int, mass: float, radius: float, length: float,
                 damping: float = 0.0) -> int:
        """A centrifugal pendulum absorber on ``rotor``: point ``mass`` (kg) on a pendulum of
        ``length`` (m) pivoted at ``radius`` (m); tuned to the order sqrt(radius / length).
        Adds the pendulum's relative angle as a degree of freedom."""
        positive(f'{name}.mass', mass, 'kg')
        positive(f'{name}.radius', radius, 'm')
        positive(f'{name}.length', length, 'm')
        in_range(f'{name}.damping', damping, 0.0, 1e3)
        node = self.node(name, 0.0, massless=True)
        self.pendulums.append((rotor, node, [float(mass), float(radius), float(length),
                                             float(damping)]))
        return node

    def variable_inertia(self, node: int, ratio: float, values: np.ndarray, slopes: np.ndarray,
                         offset: float = 0.0, name: str = '') -> int:
        """``values`` and ``slopes`` (dJ/du) over 2 pi on GRID points; rows of a 2-d array
        are a bank to blend between (``Model.blend``)."""
        values, slopes = np.atleast_2d(values), np.atleast_2d(slopes)
        self.variable.append((node, float(ratio), float(offset), values, slopes, name))
        return len(self.variable) - 1

    def torque_table(self, node: int, offset: float, tables: np.ndarray | list) -> None:
        """Torque over the cycle (4 pi) on a uniform grid; rows of a 2-d array are combined
        with the excitation's coefficients at the operating point."""
        self.tables.append((node, float(offset), np.atleast_2d(tables)))

    def total_inertia(self) -> float:
        """Sum of all inertias, the variable ones at their mean (kg m^2)."""
        return sum(self.inertia) + sum(float(v[3][0].mean()) for v in self.variable)

    def dyno(self, node: int, inertia_hint: float, bandwidth: float = 1.0) -> None:
        """A dynamometer on ``node`` holding the reference speed: PI with feed-forward of the
        mean torque, crossover at ``bandwidth`` (Hz) for the inertia it moves."""
        gain = inertia_hint * 2 * math.pi * bandwidth
        self.load = (torsion.LOAD_DYNO, node,
                     np.array([0.0, 0.0, gain, gain * 2 * math.pi * bandwidth / 4]))

    def road(self, node: int, rolling: float, aero: float) -> None:
        """Road load ``rolling + aero qdot^2`` (N m, N m s^2/rad^2) on ``node``."""
        self.load = (torsion.LOAD_ROAD, node, np.array([float(rolling), float(aero), 0.0, 0.0]))

    def build(self) -> 'Model':
        """The model of the parts collected."""
        return Model(self)


class Model:
    """A built torsional model: its state, inputs and integration, and the torques in it."""

    def __init__(self, a: Assembly):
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
        count = len(a.variable)
        self.vi_values = np.array([v[3][0] for v in a.variable]).reshape(count, GRID)
        self.vi_slopes = np.array([v[4][0] for v in a.variable]).reshape(count, GRID)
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

    def _variable(self):
        return self.vi_node, self.vi_ratio, self.vi_offset, self.vi_values, self.vi_slopes

    def blend(self, k: int, position: float) -> None:
        """Variable inertia ``k`` interpolated linearly in its bank at ``position`` (0 ..
        bank size - 1)."""
        values, slopes = self.vi_banks[k]
        lower = min(int(position), max(values.shape[0] - 2, 0))
        frac = position - lower if values.shape[0] > 1 else 0.0
        upper = min(lower + 1, values.shape[0] - 1)
        self.vi_values[k] = values[lower] + frac * (values[upper] - values[lower])
        self.vi_slopes[k] = slopes[lower] + frac * (slopes[upper] - slopes[lower])

    # Inputs.
    def set_operating_point(self, speed: float, load: float) -> None:
        """Engine speed (rad/s) for the excitation and the dyno's reference, and load (0..1)."""
        self.operating_speed, self.operating_load = speed, load
        if self.excitation is not None:
            coefficients = self.excitation_gain * np.asarray(
                self.excitation.coefficients(speed, load), dtype=float)
            if self._coefficients is None or not np.array_equal(coefficients, self._coefficients):
                self._coefficients = coefficients
                for k, parts in enumerate(self.tt_parts):
                    self.tt_tables[k] = coefficients @ parts
            if self.load_mode == torsion.LOAD_DYNO:
                self.load_par[0] = speed
                self.load_par[1] = self.excitation.mean_torque(speed, load)

    def set_actuators(self, eccentricity: float, phase: float) -> None:
        """KDF eccentricity (m) and phase (rad); held by a model without a KDF."""
        if self.kdf is not None:
            self.kdf.set(self, eccentricity, phase)

    # Integration.
    def start(self, speed: float) -> None:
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

    def advance(self, h: float, steps: int) -> None:
        """``steps`` RK4 steps of ``h`` (s)."""
        torsion.integrate(self.y, h, steps, *self._args())
        self.time += h * steps

    def record(self, h: float, every: int, rows: int) -> np.ndarray:
        """``rows`` states (rows of ``y``), one every ``every`` RK4 steps of ``h`` (s)."""
        samples = np.empty((rows, self.y.size))
        torsion.record(self.y, h, every, samples, *self._args())
        self.time += h * every * rows
        return samples

    def derivatives(self, y: np.ndarray | None = None) -> np.ndarray:
        """The time derivative of the state ``y`` (default: the model's own)."""
        out = np.empty(self.y.size)
        count = self.pd_rotor.size
        torsion.derivatives(self.y if y is None else y, out, *self._args(), np.empty(self.n),
                            np.empty(self.n), np.empty(count), np.empty(count), np.empty(count))
        return out

    # Energy.
    def kinetic_energy(self, y: np.ndarray | None = None) -> float:
        """Kinetic energy in the state ``y`` (J)."""
        y = self.y if y is None else y
        w = y[self.n:2 * self.n]
        mass = self.inertia.copy()
        for k in range(self.vi_node.size):
            mass[self.vi_node[k]] += self.variable_inertia(k, y)[0]
        energy = 0.5 * float(np.sum(mass * w * w))
        for rotor, v, (m, big, small, _) in zip(self.pd_rotor, self.pd_dof, self.pd_par,
                                                 strict=True):
            wt, wp = w[rotor], w[rotor] + w[v]
            energy += 0.5 * m * (big * big * wt * wt + small * small * wp * wp
                                 + 2 * big * small * wt * wp * math.cos(y[v]))
        return energy

    def potential_energy(self, y: np.ndarray | None = None) -> float:
        """Energy stored in the springs in the state ``y`` (J)."""
        y = self.y if y is None else y
        total = 0.0
        for k, s in enumerate(self.springs):
            delta = y[s.upstream] - (y[s.downstream] if s.downstream >= 0 else 0.0)
            total += torsion.spring_energy(self.sp_par[k], delta)
        return total

    def energy_accounts(self, y: np.ndarray | None = None) -> tuple[float, float, float]:
        """(work of the excitation, work of the load, energy dissipated) since the start (J)."""
        y = self.y if y is None else y
        e = 2 * self.n
        return y[e + torsion.WORK_TABLES], y[e + torsion.WORK_LOAD], y[e + torsion.DISSIPATED]

    def variable_inertia(self, k: int, y: np.ndarray | None = None) -> tuple[float, float]:
        """(J, dJ/dq) of variable inertia ``k`` in the state ``y``."""
        return outputs.variable_inertia(self.y if y is None else y, k, self.vi_node,
                                        self.vi_ratio, self.vi_offset, self.vi_values,
                                        self.vi_slopes)

    def index(self, name: str) -> int:
        """The degree of freedom named ``name``."""
        return self.names.index(name)

    # What the model reports, in its current state.
    def angle(self, node: int) -> float:
        """Angle of degree of freedom ``node`` (rad)."""
        return self.y[node]

    def speed(self, node: int) -> float:
        """Speed of degree of freedom ``node`` (rad/s)."""
        return self.y[self.n + node]

    def accelerations(self) -> np.ndarray:
        """Accelerations of all degrees of freedom (rad/s^2)."""
        return self.derivatives()[self.n:2 * self.n]

    def gas_torque(self, node: int) -> float:
        """The excitation's torque on ``node`` (N m): its torque tables there, at the node's
        angle."""
        return outputs.gas_torque(self.y, node, self.tt_node, self.tt_offset, self.tt_tables)

    def inertia_torque(self, k: int, acceleration: float) -> float:
        """Inertia torque of variable inertia ``k`` on its node (N m), ``-(J q'' + J' q'^2 / 2)``
        at the node's speed q' and ``acceleration`` q'' (rad/s^2)."""
        return outputs.inertia_torque(self.y, self.n, k, acceleration, *self._variable())

    def mass_torque(self, node: int, acceleration: float) -> float:
        """Inertia torque of the engine's oscillating masses on ``node`` (N m): of the variable
        inertias there but the KDF's, at the node's ``acceleration`` (rad/s^2)."""
        kdf = self.kdf.index if self.kdf is not None else -1
        return outputs.mass_torque(self.y, self.n, node, acceleration, kdf, *self._variable())

    def compensation_torque(self, acceleration: float) -> float:
        """The KDF's inertia torque on its node (N m) at the node's ``acceleration``
        (rad/s^2); NaN without a KDF."""
        if self.kdf is None:
            return math.nan
        return self.inertia_torque(self.kdf.index, acceleration)

    def spring_into(self, node: int) -> int:
        """The first spring whose downstream end is ``node``."""
        return next(k for k, s in enumerate(self.springs) if s.downstream == node)

    def spring_torque(self, k: int) -> float:
        """Torque that spring ``k`` carries (N m): elastic at its twist, dissipative at its
        rate of twist."""
        return outputs.spring_torque(self.y, self.n, k, self.sp_i, self.sp_j, self.sp_par)

    def dyno_torque(self) -> float:
        """Torque the dynamometer takes from its node (N m): feed-forward of the mean torque
        and PI on the speed error; NaN for another load."""
        return outputs.dyno_torque(self.y, self.n, self.load_mode, self.load_node, self.load_par)

    def mean_torque(self, load: float) -> float:
        """The excitation's mean torque at the operating speed and ``load`` (0..1, N m)."""
        return self.excitation.mean_torque(self.operating_speed, load)
