"""What the simulation node steps: a drivetrain model on an operating profile, with the
KDF's actuators, and the samples it reports (pure Python; the node publishes them)."""
import math

import numpy as np

from kdf_sim.common.units import CYCLE
from kdf_sim.dynamics import torsion
from kdf_sim.dynamics.drivetrain import Driveline, Sample, build_drivetrain
from kdf_sim.dynamics.steady import MAX_STEP
from kdf_sim.models.actuator import Actuator


class Simulation:
    """``engine`` (an engine model) with the flywheel ``device`` (smf, dmf or kdf with the
    ``design``) on a dynamometer that follows ``profile``; actuators move e and beta."""

    def __init__(self, engine, device, design, profile, eccentricity, phase, step_size=MAX_STEP,
                 driveline=Driveline(), load_side='dyno'):
        self.engine = engine
        self.profile = profile
        self.model = build_drivetrain(engine, device, design, driveline, load_side)
        # On a dyno the operating speed is the profile's; in a vehicle it is the crankshaft's
        # own, smoothed over about a cycle (the pressure model's speed, not its ripple).
        self.follow_crankshaft = load_side == 'vehicle'
        self.smoothed_speed = None
        self.device = device
        self.eccentricity = eccentricity  # Actuator
        self.phase = phase  # Actuator
        self.step_size = step_size
        self.time = 0.0
        m = self.model
        self.crank = m.index('crankshaft')
        self.gearbox = m.index('gearbox_input')
        self.secondary = m.index('dmf_secondary') if 'dmf_secondary' in m.names else None
        self.clutch = next(k for k, s in enumerate(m.springs) if s.downstream == self.gearbox)
        self.cylinders = [k for k in range(m.vi_node.size) if m.vi_node[k] == self.crank and
                          (m.kdf is None or k != m.kdf.index)]
        self.joint_names = ('crankshaft', 'flywheel', 'gearbox_input') + (('dmf_secondary',) if self.secondary
                                                                            is not None else ())
        speed, load = profile.at(0.0)
        m.set_operating_point(speed, load)
        m.set_actuators(eccentricity.position, phase.position)
        m.start(speed)

    def advance(self, duration):
        """Advances by ``duration`` seconds: operating point and actuators held over it,
        the model in equal RK4 steps of at most ``step_size``."""
        steps = max(1, math.ceil(duration / self.step_size - 1e-9))
        speed, load = self.profile.at(self.time)
        if self.follow_crankshaft:
            crank = self.model.y[self.model.n + self.crank]
            if self.smoothed_speed is None:
                self.smoothed_speed = crank
            self.smoothed_speed += (crank - self.smoothed_speed) * min(1.0, duration * crank / CYCLE)
            speed = max(self.smoothed_speed, 1.0)
        self.model.set_operating_point(speed, load)
        self.eccentricity.step(duration)
        self.phase.step(duration)
        self.model.set_actuators(self.eccentricity.position, self.phase.position)
        self.model.advance(duration / steps, steps)
        self.time += duration

    def sample(self):
        m = self.model
        y = m.y
        n = m.n
        acceleration = m.derivatives()[n:2 * n]
        phi, w, a = y[self.crank], y[n + self.crank], acceleration[self.crank]
        gas = sum(torsion.linear(m.tt_tables[k], y[m.tt_node[k]] - m.tt_offset[k], CYCLE)
                  for k in range(m.tt_node.size) if m.tt_node[k] == self.crank)
        masses = 0.0
        for k in self.cylinders:
            j, dj = m.variable_inertia(k)
            masses -= j * a + 0.5 * dj * w * w
        engine = gas + masses
        compensation = rod = math.nan
        psi, psi_dot = phi, w
        if m.kdf is not None:
            j, dj = m.variable_inertia(m.kdf.index)
            compensation = -(j * a + 0.5 * dj * w * w)
            psi, psi_dot, rod = m.kdf.outputs(phi, w, a)
        spring = m.springs[self.clutch]
        delta = y[spring.upstream] - y[spring.downstream]
        rate = y[n + spring.upstream] - y[n + spring.downstream]
        clutch = float(sum(torsion.spring_torque(m.sp_par[self.clutch], delta, rate)))
        load_torque = math.nan
        if m.load_mode == torsion.LOAD_DYNO:
            p = m.load_par
            load_torque = p[1] + p[2] * (y[n + m.load_node] - p[0]) + y[2 * n + torsion.DYNO]
        positions = [phi, psi, y[self.gearbox]]
        velocities = [w, psi_dot, y[n + self.gearbox]]
        efforts = [engine, compensation, clutch]
        if self.secondary is not None:
            arc = m.springs[0]
            positions.append(y[self.secondary])
            velocities.append(y[n + self.secondary])
            efforts.append(float(sum(torsion.spring_torque(m.sp_par[0], y[arc.upstream] - y[arc.downstream],
                                                           y[n + arc.upstream] - y[n + arc.downstream]))))
        _, load = self.profile.at(self.time)
        return Sample(
            time=self.time, joint_names=self.joint_names, joint_positions=tuple(positions),
            joint_velocities=tuple(velocities), joint_efforts=tuple(efforts), crank_angle=float(np.mod(phi, CYCLE)),
            speed=w, load=load, engine_torque=engine, mean_torque=m.excitation.mean_torque(m.operating_speed, load),
            compensation_torque=compensation, clutch_torque=clutch, load_torque=load_torque, rod_force=rod)


def actuators(eccentricity_max, eccentricity_rate, phase_rate, time_constant):
    """The two actuators of the mechanism: eccentricity 0 .. e_max, phase -pi .. pi."""
    return (Actuator('actuator.eccentricity', 0.0, eccentricity_max, eccentricity_rate, time_constant),
            Actuator('actuator.phase', -math.pi, math.pi, phase_rate, time_constant))
