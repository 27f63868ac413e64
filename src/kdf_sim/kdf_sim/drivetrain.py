"""Drivetrain models: ordinary differential equations of the rotating parts in SI units.

``RigidDrivetrain`` is the single mass flywheel baseline: crankshaft and flywheel as one
rigid inertia, driven by the engine torque, held at the profile's speed by a
dynamometer (PI speed control with feed-forward of the mean engine torque).
Integrated with classical fixed-step Runge-Kutta (4th order)."""
import math
from dataclasses import dataclass

from .engine import CYCLE
from .validation import positive, in_range


@dataclass
class Sample:
    """What a model reports at one instant. Angles in rad, speeds in rad/s, torques in N m,
    forces in N; a quantity the model does not have is NaN."""
    time: float
    joint_names: tuple
    joint_positions: tuple
    joint_velocities: tuple
    joint_efforts: tuple
    crank_angle: float
    speed: float
    load: float
    engine_torque: float
    mean_torque: float
    compensation_torque: float = math.nan
    clutch_torque: float = math.nan
    load_torque: float = math.nan
    rod_force: float = math.nan
    torque_sensor_torque: float = math.nan


class RigidDrivetrain:
    """Crankshaft and flywheel rigidly coupled, on a speed-controlled dynamometer.

    State: crank angle (rad, unwrapped from the cycle start), speed (rad/s), integral
    part of the dynamometer torque (N m). The dynamometer's speed loop is slow on
    purpose (``bandwidth`` well below the main engine order), so it holds the mean
    speed and leaves the vibration free."""

    joint_names = ('crankshaft', 'flywheel')

    def __init__(self, engine, profile, inertia_crankshaft=0.05, inertia_flywheel=0.10,
                 bandwidth=1.0):
        self.engine = engine
        self.profile = profile
        self.inertia_crankshaft = positive('inertia_crankshaft', inertia_crankshaft, 'kg m^2')
        self.inertia_flywheel = positive('inertia_flywheel', inertia_flywheel, 'kg m^2')
        bandwidth = in_range('dyno_bandwidth', bandwidth, 0.0, 100.0, 'Hz', low_open=True)
        inertia = self.inertia
        self.gain = inertia * 2.0 * math.pi * bandwidth  # N m s/rad, crossover at the bandwidth
        self.integral_gain = self.gain * 2.0 * math.pi * bandwidth / 4.0  # N m/rad
        speed, _ = profile.at(0.0)
        self.time = 0.0
        self.state = [0.0, speed, 0.0]

    @property
    def inertia(self):
        return self.inertia_crankshaft + self.inertia_flywheel

    def _torques(self, t, y):
        angle, speed, integral = y
        speed_ref, load = self.profile.at(t)
        engine = self.engine.torque(angle, speed, load)
        dyno = self.engine.mean_torque(speed_ref, load) + self.gain * (speed - speed_ref) + integral
        return engine, dyno, speed_ref, load

    def derivatives(self, t, y):
        engine, dyno, speed_ref, _ = self._torques(t, y)
        return (y[1], (engine - dyno) / self.inertia, self.integral_gain * (y[1] - speed_ref))

    def step(self, dt):
        """Advances the state by ``dt`` seconds (one RK4 step)."""
        t, y, f = self.time, self.state, self.derivatives
        k1 = f(t, y)
        k2 = f(t + dt / 2, [a + dt / 2 * b for a, b in zip(y, k1)])
        k3 = f(t + dt / 2, [a + dt / 2 * b for a, b in zip(y, k2)])
        k4 = f(t + dt, [a + dt * b for a, b in zip(y, k3)])
        self.state = [a + dt / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(y, k1, k2, k3, k4)]
        self.time = t + dt

    def sample(self):
        t, y = self.time, self.state
        engine, dyno, _, load = self._torques(t, y)
        acceleration = (engine - dyno) / self.inertia
        angle, speed = y[0], y[1]
        # Torque at the crankshaft-flywheel flange: what accelerates the flywheel plus the load.
        flange = self.inertia_flywheel * acceleration + dyno
        return Sample(
            time=t, joint_names=self.joint_names, joint_positions=(angle, angle),
            joint_velocities=(speed, speed), joint_efforts=(engine, flange),
            crank_angle=math.fmod(angle, CYCLE) % CYCLE, speed=speed, load=load,
            engine_torque=engine, mean_torque=self.engine.mean_torque(speed, load),
            load_torque=dyno)
