"""Periodic steady state of a drivetrain model at an operating point.

The dynamometer holds the mean speed, so the steady response repeats with the engine
cycle ``T = 4 pi / Omega``. The model is integrated cycle by cycle (a whole number of
equal steps per cycle) until two consecutive cycles agree; the order content of the last
cycle is its discrete Fourier transform: order ``k`` is bin ``2 k`` of the cycle."""
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from kdf_sim.common.units import CYCLE, RPM
from kdf_sim.common.validation import InputError
from kdf_sim.dynamics.torsion import spring_torque

if TYPE_CHECKING:  # for the annotation only: this module needs nothing of the assembly
    from kdf_sim.dynamics.assembly import Model

MAX_STEP = 2e-4  # s: the largest step of the fixed-step RK4 (convergence study in the README)


@dataclass
class SteadyState:
    """Peak values of the main-order component of each degree of freedom's speed (rpm) and
    acceleration (rad/s^2: ``order Omega`` times that of the speed, the derivative of a
    harmonic), the vibratory torque of each spring (half the peak-to-peak
    value over a cycle, N m) and the peak amplitudes of its orders 0.5, 1, .. ``max_order``
    (``torque_orders``, N m). ``cycles``: cycles integrated until two agreed."""
    speed_rpm: float
    load: float
    order: float
    names: tuple[str, ...]
    main_order_speed_rpm: dict[str, float]
    main_order_acceleration: dict[str, float]
    vibratory_torque: dict[str, float]
    mean_speed_rpm: dict[str, float]
    cycles: int
    converged: bool
    samples: np.ndarray | None = field(repr=False, default=None)
    torque_orders: dict[str, np.ndarray] = field(repr=False, default_factory=dict)


def order_amplitude(values: np.ndarray, order: float) -> float | np.ndarray:
    """Peak amplitude of order ``order`` in samples uniform over one cycle (4 pi), along the
    last axis (one per row of a 2-D ``values``)."""
    n = values.shape[-1]
    phase = np.exp(-2j * math.pi * (2 * order) * np.arange(n) / n)
    return 2.0 * np.abs(values @ phase) / n


def steady_state(model: 'Model', speed: float, load: float, order: float,
                 eccentricity: float = 0.0, phase: float = 0.0, tolerance: float = 1e-4,
                 max_cycles: int = 200, min_cycles: int = 4, max_step: float = MAX_STEP,
                 warm: bool = False, max_order: float = 12.0) -> SteadyState:
    """Steady state of ``model`` at ``speed`` (rad/s) and ``load``; amplitudes of ``order``.
    ``tolerance``: largest change of any speed sample between two cycles, relative to the
    speed. ``warm``: continue from the model's state (the neighbouring operating point).
    ``max_order``: the highest order of the springs' torques kept."""
    if speed <= 0:
        raise InputError('speed', f'must be > 0 rad/s, got {speed:g}')
    model.set_operating_point(speed, load)
    model.set_actuators(eccentricity, phase)
    if not warm:
        model.start(speed)
    period = CYCLE / speed
    steps = math.ceil(period / max_step)
    h = period / steps
    n = model.n
    previous = None
    converged = False
    cycles = 0
    while cycles < max_cycles:
        samples = model.record(h, 1, steps)
        cycles += 1
        speeds = samples[:, n:2 * n]
        if previous is not None and cycles >= min_cycles:
            if np.max(np.abs(speeds - previous)) <= tolerance * speed:
                converged = True
                break
        previous = speeds
    speeds = samples[:, n:2 * n].T
    twist, orders = {}, {}
    wanted = np.arange(1, int(2 * max_order) + 1) / 2
    for k, s in enumerate(model.springs):
        grounded = s.downstream < 0
        delta = samples[:, s.upstream] - (0.0 if grounded else samples[:, s.downstream])
        rate = samples[:, n + s.upstream] - (0.0 if grounded else samples[:, n + s.downstream])
        torque = np.array([sum(spring_torque(model.sp_par[k], d, r))
                           for d, r in zip(delta, rate, strict=True)])
        twist[s.name] = 0.5 * float(np.ptp(torque))
        orders[s.name] = np.array([order_amplitude(torque, o) for o in wanted])
    amplitudes = order_amplitude(speeds, order)
    return SteadyState(
        speed_rpm=speed / RPM, load=load, order=order, names=model.names,
        main_order_speed_rpm={name: float(amplitudes[i]) / RPM
                              for i, name in enumerate(model.names)},
        main_order_acceleration={name: float(amplitudes[i] * order * speed)
                                 for i, name in enumerate(model.names)},
        vibratory_torque=twist,
        mean_speed_rpm={name: float(np.mean(speeds[i])) / RPM
                        for i, name in enumerate(model.names)},
        cycles=cycles, converged=converged, samples=samples, torque_orders=orders)
