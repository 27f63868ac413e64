"""What the simulation node steps: a drivetrain model on an operating profile, with the
KDF's actuators, and the samples it reports (pure Python; the node publishes them)."""
import math
from typing import TYPE_CHECKING

import numpy as np

from kdf_sim.common.units import CYCLE
from kdf_sim.dynamics.drivetrain import Driveline, EngineModel, Sample, build_drivetrain
from kdf_sim.dynamics.steady import MAX_STEP
from kdf_sim.models.actuator import Actuator
from kdf_sim.models.designs import Design
from kdf_sim.models.profile import Profile

if TYPE_CHECKING:
    from kdf_sim.models.crankshaft import Crankshaft


class Simulation:
    """``engine`` (an engine model) with the flywheel ``device`` (smf, dmf or kdf with the
    ``design``) on a dynamometer that follows ``profile`` (or in a vehicle: ``load_side``);
    actuators move e and beta. The model takes RK4 steps of at most ``step_size`` (s)."""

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
        # Where the engine acts: the crankshaft, or the throws of a crankshaft chain.
        self.engine_nodes = sorted({int(n) for n in m.tt_node})
        self.gearbox = m.index('gearbox_input')
        self.secondary = m.index('dmf_secondary') if 'dmf_secondary' in m.names else None
        self.clutch = m.spring_into(self.gearbox)
        self.arc = m.spring_into(self.secondary) if self.secondary is not None else None
        self.joint_names = ('crankshaft', 'flywheel', 'gearbox_input') + (
            ('dmf_secondary',) if self.secondary is not None else ())
        speed, load = profile.at(0.0)
        m.set_operating_point(speed, load)
        m.set_actuators(eccentricity.position, phase.position)
        m.start(speed)

    def advance(self, duration: float) -> None:
        """Advances by ``duration`` seconds: operating point and actuators held over it,
        the model in equal RK4 steps of at most ``step_size``."""
        steps = max(1, math.ceil(duration / self.step_size - 1e-9))
        speed, load = self.profile.at(self.time)
        if self.follow_crankshaft:
            crank = self.model.speed(self.crank)
            if self.smoothed_speed is None:
                self.smoothed_speed = crank
            self.smoothed_speed += ((crank - self.smoothed_speed)
                                    * min(1.0, duration * crank / CYCLE))
            speed = max(self.smoothed_speed, 1.0)
        self.model.set_operating_point(speed, load)
        self.eccentricity.step(duration)
        self.phase.step(duration)
        self.model.set_actuators(self.eccentricity.position, self.phase.position)
        self.model.advance(duration / steps, steps)
        self.time += duration

    def sample(self) -> Sample:
        """What the drivetrain reports now: the joints crankshaft, flywheel (the KDF's, else
        the crankshaft), gearbox input and the DMF secondary if there is one, with the
        engine's torque (gas and oscillating masses, on every throw of a crankshaft chain), the
        KDF's, the clutch's and the dynamometer's."""
        m = self.model
        phi, w = m.angle(self.crank), m.speed(self.crank)
        accelerations = m.accelerations()
        a = accelerations[self.crank]
        engine = sum((m.gas_torque(n) + m.mass_torque(n, accelerations[n])
                      for n in self.engine_nodes), 0.0)
        compensation = m.compensation_torque(a)
        psi, psi_dot, rod = m.kdf.outputs(phi, w, a) if m.kdf is not None else (phi, w, math.nan)
        clutch = m.spring_torque(self.clutch)
        positions = [phi, psi, m.angle(self.gearbox)]
        velocities = [w, psi_dot, m.speed(self.gearbox)]
        efforts = [engine, compensation, clutch]
        if self.secondary is not None:
            positions.append(m.angle(self.secondary))
            velocities.append(m.speed(self.secondary))
            efforts.append(m.spring_torque(self.arc))
        _, load = self.profile.at(self.time)
        return Sample(
            time=self.time, joint_names=self.joint_names, joint_positions=tuple(positions),
            joint_velocities=tuple(velocities), joint_efforts=tuple(efforts),
            crank_angle=float(np.mod(phi, CYCLE)), speed=w, load=load, engine_torque=engine,
            mean_torque=m.mean_torque(load), compensation_torque=compensation,
            clutch_torque=clutch, load_torque=m.dyno_torque(), rod_force=rod)


def actuators(eccentricity_max: float, eccentricity_rate: float, phase_rate: float,
              time_constant: float) -> tuple[Actuator, Actuator]:
    """The two actuators of the mechanism: eccentricity 0 .. e_max (m), phase -pi .. pi
    (rad), with their rate limits (m/s, rad/s) and ``time_constant`` (s)."""
    return (Actuator('actuator.eccentricity', 0.0, eccentricity_max, eccentricity_rate,
                     time_constant),
            Actuator('actuator.phase', -math.pi, math.pi, phase_rate, time_constant))
