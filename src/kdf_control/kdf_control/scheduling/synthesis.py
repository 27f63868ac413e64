"""Parameter synthesis (paper section 4, eq. 8): least squares of the mechanism's drive
torque, from the full reduced inertia (flywheel, planet, pin block, rod, counterweight),
against a demanded compensation torque over one period.

``Z(p) = sum_k [M(phi_k, p) - M_des(phi_k)]^2`` is minimised over chosen parameters ``p``
within bounds. The phase ``beta`` only shifts the mechanism's torque pattern in ``phi``
(the mechanism's shape relative to the carrier depends on ``i (phi - beta)`` alone), so it is
free of bounds and reported modulo ``2 pi / i``; the start is taken from the main-order
phases of demand and mechanism, which avoids the local minima of a periodic parameter."""
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares

from kdf_sim.common.units import wrap_phase
from kdf_sim.common.validation import InputError, in_range, shown
from kdf_sim.models.designs import Design
from kdf_sim.models.engine import SliderCrankEngine
from kdf_sim.models.mechanism import dynamics, parameter_range

# Parameters that can be fitted, besides eccentricity and phase: the design's names.
DESIGN_PARAMETERS = ('flywheel', 'planet_mass', 'planet_inertia', 'pin_mass', 'rod_mass',
                     'rod_inertia', 'counterweight_inertia', 'r_cg', 'r_pg', 'crank_radius',
                     'rod_length')


@dataclass
class Synthesis:
    """Fitted ``values`` by name (SI units: m, rad, kg m^2, ...), the residual, and which
    bounds are active (the fit lies on them: the demand exceeds what the bounds allow).
    ``main_order_residual`` is the main-order amplitude of the residual over that of the
    demand (0: the main order fully compensated)."""
    values: dict
    residual_rms: float
    objective: float
    demand_rms: float
    active_bounds: dict
    main_order_residual: float
    success: bool
    message: str
    evaluations: int

    @property
    def relative_residual(self) -> float:
        """RMS of the residual over the RMS of the demand (0: exact, 1: nothing compensated)."""
        return self.residual_rms / self.demand_rms if self.demand_rms > 0 else 0.0


def mechanism_torque(design: Design, eccentricity: float, phase: float, phi: np.ndarray,
                     speed: float) -> np.ndarray:
    """Drive torque of the mechanism (N m) at uniform ``speed`` (rad/s) over ``phi``."""
    return dynamics(design.geometry, design.masses, eccentricity, phase, phi).drive_torque(speed)


def main_order_coefficient(values: np.ndarray, phi: np.ndarray, order: float) -> complex:
    """Complex coefficient c of ``Re(c exp(j order phi))`` in samples over whole periods."""
    return 2.0 * np.mean(values * np.exp(-1j * order * phi))


def synthesise(design: Design, phi: ArrayLike, demand: ArrayLike, speed: float,
               free: dict[str, tuple[float, float]] | None = None,
               start: dict[str, float] | None = None) -> Synthesis:
    """Fits eccentricity, phase and the ``free`` design parameters ({name: (low, high)})
    so that the mechanism's drive torque at ``speed`` matches ``demand`` (N m, at the
    angles ``phi``, uniform over whole periods of the mechanism, endpoint excluded).

    The eccentricity is bounded by [0, design.eccentricity_max]; ``start`` may give
    initial values by name."""
    free = {name: checked_bounds(name, bounds) for name, bounds in (free or {}).items()}
    phi = np.asarray(phi, dtype=float)
    demand = np.asarray(demand, dtype=float)
    if phi.shape != demand.shape or phi.size < 8:
        raise InputError('demand', 'needs at least 8 samples, as many as angles')
    ratio = design.geometry.ratio
    start = dict(start or {})
    e_max = design.eccentricity_max
    e0, beta0 = start.get('eccentricity'), start.get('phase')
    if e0 is None or beta0 is None:
        e0, beta0 = linear_start(design, phi, demand, speed)
    names = ['eccentricity', 'phase'] + list(free)
    low = np.array([0.0, -np.inf] + [free[n][0] for n in free])
    high = np.array([e_max, np.inf] + [free[n][1] for n in free])
    current = {**{n: design_value(design, n) for n in free},
               **{n: v for n, v in start.items() if n in free}}
    x0 = np.array([min(max(e0, 0.0), e_max), beta0] + [current[n] for n in free])
    x0 = np.clip(x0, low, high)

    def residual(x: np.ndarray) -> np.ndarray:
        try:
            trial = (design.with_parameters(**dict(zip(names[2:], x[2:], strict=True))) if free
                     else design)
            return mechanism_torque(trial, x[0], x[1], phi, speed) - demand
        except InputError:
            # A trial that cannot assemble: a large residual steers the fit away from it.
            return np.full(demand.shape, 1e3 * (np.max(np.abs(demand)) + 1.0))

    scale = np.where(np.isfinite(high - low), np.abs(high - low), 1.0)
    scale[0], scale[1] = max(e_max, 1e-6), 1.0
    fit = least_squares(residual, x0, bounds=(low, high), x_scale=scale, xtol=1e-12, ftol=1e-12,
                        gtol=1e-12, method='trf')
    x = fit.x.copy()
    period = 2 * math.pi / ratio
    x[1] = wrap_phase(x[1], period)  # equivalent phases: the one nearest 0
    values = dict(zip(names, x.tolist(), strict=True))
    active = {name: 'lower' if flag < 0 else 'upper'
              for name, flag in zip(names, fit.active_mask, strict=True) if flag}
    r = fit.fun
    c_demand = abs(main_order_coefficient(demand, phi, ratio))
    main = abs(main_order_coefficient(r, phi, ratio)) / c_demand if c_demand > 0 else 0.0
    return Synthesis(values=values, residual_rms=float(np.sqrt(np.mean(r ** 2))),
                     objective=float(np.sum(r ** 2)),
                     demand_rms=float(np.sqrt(np.mean(demand ** 2))), active_bounds=active,
                     main_order_residual=float(main), success=bool(fit.success),
                     message=str(fit.message), evaluations=int(fit.nfev))


def checked_bounds(name: object, bounds: tuple[float, float]) -> tuple[float, float]:
    """The bounds (low, high) of a free parameter as floats; InputError unless ``name`` is
    one of DESIGN_PARAMETERS and low < high, both within the parameter's physical range."""
    if not isinstance(name, str) or name not in DESIGN_PARAMETERS:
        raise InputError(f'free.{shown(name, quote=False)}',
                         f'is not a parameter (allowed: {", ".join(DESIGN_PARAMETERS)})')
    low, high, unit = parameter_range(name)
    lower = in_range(f'free.{name}[0]', bounds[0], low, high, unit)
    upper = in_range(f'free.{name}[1]', bounds[1], low, high, unit)
    if not lower < upper:
        raise InputError(f'free.{name}', f'the bounds [low, high] must increase, got '
                                         f'[{lower:g}, {upper:g}]')
    return lower, upper


def design_value(design: Design, name: str) -> float:
    """The design's value of a parameter named in DESIGN_PARAMETERS."""
    part = design.geometry if hasattr(design.geometry, name) else design.masses
    return getattr(part, name)


def linear_start(design: Design, phi: np.ndarray, demand: np.ndarray,
                 speed: float) -> tuple[float, float]:
    """Eccentricity and phase that match the demand's main order, from the mechanism's
    main order at a reference eccentricity (its torque grows about in proportion to e,
    and the phase shifts it by ``beta`` in ``phi``)."""
    order = design.geometry.ratio
    reference = 0.5 * design.eccentricity_max
    c_mech = main_order_coefficient(mechanism_torque(design, reference, 0.0, phi, speed), phi,
                                    order)
    c_demand = main_order_coefficient(demand, phi, order)
    if abs(c_mech) == 0.0:
        return 0.0, 0.0
    eccentricity = reference * abs(c_demand) / abs(c_mech)
    # M(phi; beta) = M(phi - beta; 0): its coefficient is c_mech exp(-j order beta).
    phase = (np.angle(c_mech) - np.angle(c_demand)) / order
    return float(eccentricity), float(phase)


def engine_demand(engine: SliderCrankEngine, speed: float, load: float,
                  phi: np.ndarray) -> np.ndarray:
    """The compensation torque an engine asks for: its torque's fluctuating part (N m)."""
    torque = engine.torque(phi, speed, load)
    return torque - np.mean(torque)


def period_angles(design: Design, points: int = 720) -> np.ndarray:
    """``points`` uniform angles over one period 2 pi / i of the mechanism, endpoint excluded."""
    return np.linspace(0.0, 2 * math.pi / design.geometry.ratio, points, endpoint=False)
