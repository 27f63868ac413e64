"""What the simulation node steps: a drivetrain model on an operating profile, with the
KDF's actuators, and the samples it reports, a block of samples in one compiled call (no
ROS; the node publishes them)."""
import math
from typing import TYPE_CHECKING

import numpy as np

from kdf_sim.common.units import CYCLE
from kdf_sim.dynamics import outputs
from kdf_sim.dynamics.drivetrain import Driveline, EngineModel, Sample, build_drivetrain
from kdf_sim.dynamics.steady import MAX_STEP
from kdf_sim.models.actuator import Actuator
from kdf_sim.models.designs import Design
from kdf_sim.models.profile import Profile

if TYPE_CHECKING:
    from kdf_sim.models.crankshaft import Crankshaft


# A sample's channels: each joint's fields, then the torques (name, unit).
JOINT_FIELDS = (('position', 'rad'), ('velocity', 'rad/s'), ('effort', 'N m'))
TORQUES = (('load_torque', 'N m'), ('rod_force', 'N'))


class Simulation:
    """``engine`` (an engine model) with the flywheel ``device`` (smf, dmf or kdf with the
    ``design``) on a dynamometer that follows ``profile`` (or in a vehicle: ``load_side``);
    actuators move e and beta. The model takes RK4 steps of at most ``step_size`` (s).

    Each sample reports ``channels`` (name, unit): ``joint/position`` (rad), ``joint/velocity``
    (rad/s) and ``joint/effort`` (N m) of each of ``joint_names``, then ``load_torque`` and
    ``rod_force``, computed inside the compiled model (``kdf_sim.dynamics.outputs``)."""

    def __init__(self, engine: EngineModel, device: str, design: Design, profile: Profile,
                 eccentricity: Actuator, phase: Actuator, step_size: float = MAX_STEP,
                 driveline: Driveline | None = None, load_side: str = 'dyno',
                 crankshaft: 'Crankshaft | None' = None):
        self.engine = engine
        self.profile = profile
        self.model = build_drivetrain(engine, device, design, driveline, load_side,
                                      crankshaft=crankshaft)
        # On a dyno the operating speed is the profile's; in a vehicle it is the crankshaft's
        # own, smoothed over about a cycle (the pressure model's speed, not its ripple).
        self.follow_crankshaft = load_side == 'vehicle'
        self.smoothed_speed = None
        self.device = device
        self.eccentricity = eccentricity
        self.phase = phase
        self.step_size = step_size
        self.time = 0.0
        m = self.model
        self.crank = m.index('crankshaft')
        gearbox = m.index('gearbox_input')
        secondary = m.index('dmf_secondary') if 'dmf_secondary' in m.names else -1
        self.joint_names = ('crankshaft', 'flywheel', 'gearbox_input') + (
            ('dmf_secondary',) if secondary >= 0 else ())
        self.channels = tuple((f'{joint}/{field}', unit) for field, unit in JOINT_FIELDS
                              for joint in self.joint_names) + TORQUES
        layout = np.array([self.crank, gearbox, secondary, m.spring_into(gearbox),
                           m.spring_into(secondary) if secondary >= 0 else -1,
                           m.kdf.index if m.kdf is not None else -1], dtype=np.int64)
        # Where the engine acts: the crankshaft, or the throws of a crankshaft chain.
        engine_nodes = np.array(sorted({int(n) for n in m.tt_node}), dtype=np.int64)
        kdf = m.kdf
        self._outputs = (layout, engine_nodes,
                         kdf.current if kdf else np.zeros((outputs.LEVER + 1, 2)),
                         kdf.parameters if kdf else np.zeros(outputs.FLYWHEEL + 1))
        self._operating_point = self._mean_torque = None  # (key, value) last computed
        speed, load = profile.at(0.0)
        m.set_operating_point(speed, load)
        m.set_actuators(eccentricity.position, phase.position)
        m.start(speed)

    def advance(self, period: float, samples: int = 1) -> np.ndarray:
        """Advances by ``samples`` samples of ``period`` s each, the model in equal RK4 steps
        of at most ``step_size`` per sample; the operating point and the actuators are set at
        the start and held over them (the actuators stepped over the whole span). Returns the
        channels of each sample: rows as ``channels``, a column per sample."""
        span = period * samples
        speed, load = self.profile.at(self.time)
        m = self.model
        if self.follow_crankshaft:
            crank = m.speed(self.crank)
            if self.smoothed_speed is None:
                self.smoothed_speed = crank
            self.smoothed_speed += ((crank - self.smoothed_speed)
                                    * min(1.0, span * crank / CYCLE))
            speed = max(self.smoothed_speed, 1.0)
        # The tables at an operating point are made once (a steady run's samples share it).
        key = (speed, load, m.excitation_gain)
        if key != self._operating_point:
            m.set_operating_point(speed, load)
            self._operating_point = key
        self.eccentricity.step(span)
        self.phase.step(span)
        m.set_actuators(self.eccentricity.position, self.phase.position)
        steps = max(1, math.ceil(period / self.step_size - 1e-9))
        channels = np.empty((len(self.channels), samples))
        clock = np.array([self.time, m.time])
        outputs.advance_block(m.y, period / steps, steps, clock, period, *m._args(),
                              *self._outputs, channels)
        self.time, m.time = float(clock[0]), float(clock[1])
        return channels

    def sample(self, channels: np.ndarray | None = None) -> Sample:
        """What the drivetrain reports now, from the ``channels`` of its last sample (the last
        column ``advance`` returned) or, without them, computed from its state: the joints
        crankshaft, flywheel (the KDF's, else the crankshaft), gearbox input and the DMF
        secondary if there is one, with the engine's torque (gas and oscillating masses, on
        every throw of a crankshaft chain), the KDF's, the clutch's and the dynamometer's."""
        if channels is None:
            channels = self.state_channels()[:, 0]
        j = len(self.joint_names)
        crank_angle, speed, load, engine, mean = self.operating_point(channels)
        return Sample(
            time=self.time, joint_names=self.joint_names, joint_positions=tuple(channels[:j]),
            joint_velocities=tuple(channels[j:2 * j]),
            joint_efforts=tuple(channels[2 * j:3 * j]), crank_angle=crank_angle, speed=speed,
            load=load, engine_torque=engine, mean_torque=mean,
            compensation_torque=channels[2 * j + 1], clutch_torque=channels[2 * j + 2],
            load_torque=channels[3 * j], rod_force=channels[3 * j + 1])

    def operating_point(self, channels: np.ndarray) -> tuple[float, float, float, float, float]:
        """The engine's state in the ``channels`` of the last sample: crank angle in the cycle
        [0, 4 pi) (rad), speed (rad/s), load (0..1), engine torque and mean torque (N m)."""
        j = len(self.joint_names)
        _, load = self.profile.at(self.time)
        return (float(channels[0]) % CYCLE, float(channels[j]), load, float(channels[2 * j]),
                self.mean_torque(load))

    def state_channels(self) -> np.ndarray:
        """The channels of the state now, as ``advance`` returns those of one sample."""
        column = np.empty((len(self.channels), 1))
        outputs.sample_outputs(self.model.y, *self.model._args(), *self._outputs, column, 0)
        return column

    def mean_torque(self, load: float) -> float:
        """The engine's mean torque (N m) at the operating speed and ``load`` (0..1)."""
        key = (self.model.operating_speed, load)
        if self._mean_torque is None or self._mean_torque[0] != key:
            self._mean_torque = (key, self.model.mean_torque(load))
        return self._mean_torque[1]


def actuators(eccentricity_max: float, eccentricity_rate: float, phase_rate: float,
              time_constant: float) -> tuple[Actuator, Actuator]:
    """The two actuators of the mechanism: eccentricity 0 .. e_max (m), phase -pi .. pi
    (rad), with their rate limits (m/s, rad/s) and ``time_constant`` (s)."""
    return (Actuator('actuator.eccentricity', 0.0, eccentricity_max, eccentricity_rate,
                     time_constant),
            Actuator('actuator.phase', -math.pi, math.pi, phase_rate, time_constant))
