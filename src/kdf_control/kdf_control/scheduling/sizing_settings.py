"""The settings of a KDF candidate over an operating map, fast (for ``kdf design``): at every
map point the eccentricity and phase that the lookup table's synthesis would choose, and the
main-order residual, rod force and drive torque there.

At uniform speed the drive torque is ``J'(phi) Omega^2 / 2`` (mechanism.Dynamics): at a
setting it is exactly proportional to ``Omega^2``, and so are the rod force and the torque's
harmonic coefficients. The phase ``beta`` only shifts the pattern in ``phi``: the
coefficient at the order ``h i`` turns by ``exp(-j h i beta)``. A candidate is therefore
tabulated once, per unit ``Omega^2``, at a few eccentricities of its travel, its harmonic
coefficients and peaks taken as polynomials in the eccentricity through those points. At a
map point
the synthesis's least squares over one period (eq. 8) is, by Parseval, the least squares
over the harmonics ``h i``; it is solved for ``(e, beta)`` by a few Newton steps from the
setting that cancels the main order alone. At those settings the crankshaft's irregularity
and the stability of the driveline's first mode follow (``sizing_irregularity``)."""
import math
from dataclasses import dataclass

import numpy as np

from kdf_control.scheduling.sizing_irregularity import DEFAULT_CRANK, CrankSide, irregularity
from kdf_control.scheduling.synthesis import engine_demand, main_order_coefficient, period_angles
from kdf_sim.common.units import RPM
from kdf_sim.models.designs import Design
from kdf_sim.models.engine import SliderCrankEngine
from kdf_sim.models.mechanism import dynamics, rod_force

# Eccentricities of the table, as fractions of the travel (0 is exact: no motion, no
# torque). A polynomial of degree 4 through them and 0 follows the main-order coefficient to
# 1e-4 and the peaks to 0.2 % over the travel (measured on the fronts of both engines; a
# point near 0 keeps the polynomial from extrapolating there, where the map's high speeds
# set the peaks).
FRACTIONS = np.array([0.1, 0.4, 0.7, 1.0])
_POWERS = np.arange(1, FRACTIONS.size + 1)
_FIT = np.linalg.inv(FRACTIONS[:, None] ** _POWERS[None, :])
# Orders i .. 4 i: the mechanism's 5 i is below 1 % of its i, and the weighted residual of
# the designs on the fronts moves by < 0.05 % with 1 .. 6 (which meets the synthesis's).
HARMONICS = np.arange(1, 5)
ANGLES = 128  # per period 2 pi / i: harmonics and peaks to 0.1 % of 720 angles
STEPS = 3  # Newton steps: then within 1e-5 of the synthesis's settings (test_sizing)
START = np.linspace(0.0, 1.0, 65)  # eccentricity fractions of the main-order-only start


@dataclass(frozen=True)
class Response:
    """A candidate per unit speed^2 (``Omega = 1 rad/s``) at phase 0, as polynomials in
    ``e / e_max`` (coefficients of the powers 1, 2, ..): ``coefficients`` of its drive
    torque's harmonics ``h i`` (N m s^2, one row per harmonic), ``drive_torque`` and
    ``rod_force``, the peaks of |drive torque| (N m s^2) and |rod force| (N s^2) over a
    period; ``inertia``: the largest period-mean reduced inertia at the crankshaft over the
    travel (kg m^2); ``mean_inertia``: that period mean (kg m^2) as a polynomial of the
    powers 0, 1, 2, ..."""

    coefficients: np.ndarray
    drive_torque: np.ndarray
    rod_force: np.ndarray
    inertia: float
    mean_inertia: np.ndarray
    eccentricity_max: float
    ratio: float


def response(design: Design, angles: int = ANGLES) -> Response:
    """The table of ``design`` (the phase shifts no peak: it is taken 0)."""
    phi = period_angles(design, angles)
    ratio = design.geometry.ratio
    samples, torques, forces, means = [], [], [], []
    # At e = 0 the mechanism turns rigidly: its inertia is constant.
    rigid = float(dynamics(design.geometry, design.masses, 0.0, 0.0, phi[:1]).inertia[0])
    for e in FRACTIONS * design.eccentricity_max:
        d = dynamics(design.geometry, design.masses, float(e), 0.0, phi)
        torque = d.drive_torque(1.0)
        # Over one period the orders h i are the FFT's bins h: main_order_coefficient's sums.
        samples.append(2.0 * np.fft.rfft(torque)[HARMONICS] / angles)
        torques.append(np.max(np.abs(torque)))
        forces.append(np.max(np.abs(rod_force(d.kinematics, design.masses.flywheel, 1.0))))
        means.append(float(np.mean(d.inertia)))
    return Response(coefficients=(_FIT @ np.array(samples)).T, drive_torque=_FIT @ torques,
                    rod_force=_FIT @ forces, inertia=max(means),
                    mean_inertia=np.concatenate(([rigid], _FIT @ (np.array(means) - rigid))),
                    eccentricity_max=design.eccentricity_max, ratio=ratio)


@dataclass(frozen=True)
class MapDemand:
    """The engine over an operating map: speeds (rad/s), the coefficients of its fluctuating
    torque at the orders ``h i`` (N m; speeds x loads x harmonics) and the map's weights
    (speeds x loads, summing to 1)."""

    speed: np.ndarray
    harmonics: np.ndarray
    weight: np.ndarray

    @property
    def amplitude(self) -> np.ndarray:
        """The main-order amplitude of the engine's torque (N m, speeds x loads)."""
        return np.abs(self.harmonics[..., 0])

    @property
    def rms(self) -> float:
        """Weighted RMS of the engine's main order over the map (N m): the residual with no
        compensation."""
        return float(np.sqrt(np.sum(self.weight * self.amplitude ** 2)))


def map_demand(engine: SliderCrankEngine, speed_rpm: np.ndarray, load: np.ndarray,
               weight: np.ndarray, ratio: float, angles: int = 360) -> MapDemand:
    """The engine's harmonics at the orders ``h ratio`` at each map point, over one period."""
    phi = np.linspace(0.0, 2 * math.pi / ratio, angles, endpoint=False)
    harmonics = [[[main_order_coefficient(torque, phi, h * ratio) for h in HARMONICS]
                  for torque in (engine_demand(engine, n * RPM, x, phi) for x in load)]
                 for n in speed_rpm]
    return MapDemand(speed=np.asarray(speed_rpm, dtype=float) * RPM,
                     harmonics=np.array(harmonics), weight=np.asarray(weight, dtype=float))


@dataclass(frozen=True)
class MapFigures:
    """A candidate over the map at its settings: eccentricity (m) and phase (rad) grids, the
    main-order residual (N m grid) and its weighted RMS, the largest rod force (N) and
    drive torque (N m) at those settings, the crankshaft's rigid-body ``irregularity`` and
    the driveline's first-mode Floquet ``multiplier`` (grids; ``sizing_irregularity``)."""

    eccentricity: np.ndarray
    phase: np.ndarray
    residual: np.ndarray
    rms: float
    rod_force: float
    drive_torque: float
    irregularity: np.ndarray
    multiplier: np.ndarray

    @property
    def max_irregularity(self) -> float:
        """The largest irregularity over the map; infinite if the first mode is unstable at
        some point (its swing grows without bound)."""
        return float(np.max(self.irregularity)) if np.max(self.multiplier) < 1.0 else math.inf


def on_map(table: Response, demand: MapDemand, crank: CrankSide = DEFAULT_CRANK) -> MapFigures:
    """The candidate tabulated in ``table`` at every point of ``demand``, on a crankshaft
    with ``crank``."""
    return on_maps([table], demand, crank)[0]


def on_maps(tables: list[Response], demand: MapDemand,
            crank: CrankSide = DEFAULT_CRANK) -> list[MapFigures]:
    """``on_map`` of each table (of one main order), computed together: the fits of all
    candidates and map points are one set of array operations."""
    shape = demand.harmonics.shape[:2]
    ratio = tables[0].ratio
    stack = np.stack([t.coefficients.T for t in tables])  # candidates x powers x harmonics
    target = demand.harmonics.reshape(-1, HARMONICS.size)
    square = np.repeat(demand.speed ** 2, shape[1])
    fraction, phase = _start(stack, ratio, target, square)
    for _ in range(STEPS):
        fraction, phase = _step(stack, ratio, target, square, fraction, phase)
    mechanism = _harmonics(stack, fraction)[0] * np.exp(-1j * ratio * HARMONICS
                                                        * phase[..., None])
    left = target - square[:, None] * mechanism
    mean = np.stack([t.mean_inertia for t in tables])
    inertia = mean[:, :1] + (fraction[..., None] ** _POWERS @ mean[:, 1:, None])[..., 0]
    speed = np.tile(np.repeat(demand.speed, shape[1]), len(tables))
    delta, multiplier = irregularity(left.reshape(-1, HARMONICS.size),
                                     mechanism.reshape(-1, HARMONICS.size), inertia.ravel(),
                                     speed, ratio, crank)
    residual = np.abs(left[..., 0])
    figures = []
    for c, (t, s, beta, main) in enumerate(zip(tables, fraction, phase, residual, strict=True)):
        at = slice(c * s.size, (c + 1) * s.size)
        figures.append(MapFigures(
            eccentricity=(s * t.eccentricity_max).reshape(shape), phase=beta.reshape(shape),
            residual=main.reshape(shape), rms=float(np.sqrt(np.sum(demand.weight.ravel()
                                                                   * main ** 2))),
            rod_force=float(np.max(square * (s[:, None] ** _POWERS @ t.rod_force))),
            drive_torque=float(np.max(square * (s[:, None] ** _POWERS @ t.drive_torque))),
            irregularity=delta[at].reshape(shape), multiplier=multiplier[at].reshape(shape)))
    return figures


def _harmonics(stack, fraction, derivatives=0):
    """The coefficients (candidates, points, harmonics) at the eccentricity fractions
    (candidates, points), and their first ``derivatives`` derivatives by the fraction."""
    s = fraction[..., None]
    factor, powers, rows = np.ones(_POWERS.size), _POWERS.copy(), []
    for _ in range(derivatives + 1):
        # A power below 0 has the factor 0 (the derivative of a constant).
        rows.append((factor * s ** np.maximum(powers, 0)) @ stack)
        factor, powers = factor * powers, powers - 1
    return rows


def _start(stack, ratio, target, square):
    """The setting that cancels the main order alone (its amplitude grows with e; past the
    largest the travel saturates), the phase turning the mechanism's onto the demand's."""
    grid = np.broadcast_to(START, (stack.shape[0], START.size))
    amplitude = np.maximum.accumulate(np.abs(_harmonics(stack, grid)[0][..., 0]), axis=1)
    need = np.abs(target[:, 0]) / square
    fraction = np.array([np.interp(need, a, START) for a in amplitude])
    main = _harmonics(stack, fraction)[0][..., 0]
    return fraction, (np.angle(main) - np.angle(target[:, 0])) / ratio


def _step(stack, ratio, target, square, fraction, phase):
    """One Newton step of the least squares over the harmonics, the fraction kept in [0, 1]
    (at a bound the phase alone moves). Newton, not Gauss-Newton: where the travel saturates
    the residual is large, and Gauss-Newton's curvature (|mechanism|^2 instead of
    |demand| |mechanism|) overshoots the phase and diverges once the demand is twice what the
    mechanism gives."""
    values, slopes, curvatures = _harmonics(stack, fraction, 2)
    orders = 1j * ratio * HARMONICS
    turn = square[:, None] * np.exp(-orders * phase[..., None])
    residual = target - values * turn
    r_s, r_p = -slopes * turn, orders * values * turn
    r_ss, r_sp, r_pp = -curvatures * turn, orders * slopes * turn, -orders ** 2 * values * turn

    def dot(x, y):
        return np.sum(np.real(np.conj(x) * y), axis=-1)
    g_s, g_p = dot(r_s, residual), dot(r_p, residual)
    gn_ss, gn_sp, gn_pp = dot(r_s, r_s), dot(r_s, r_p), dot(r_p, r_p)
    h_ss, h_sp = gn_ss + dot(residual, r_ss), gn_sp + dot(residual, r_sp)
    h_pp = gn_pp + dot(residual, r_pp)
    # Far from a minimum the Hessian may be indefinite: Gauss-Newton's there.
    convex = (h_ss > 0) & (h_pp > 0) & (h_ss * h_pp > h_sp ** 2)
    h_ss, h_sp = np.where(convex, h_ss, gn_ss), np.where(convex, h_sp, gn_sp)
    h_pp = np.where(convex, h_pp, gn_pp) + 1e-30
    determinant = h_ss * h_pp - h_sp ** 2 + 1e-30
    moved = fraction - (h_pp * g_s - h_sp * g_p) / determinant
    step_phase = -(h_ss * g_p - h_sp * g_s) / determinant
    alone = gn_pp + dot(residual, r_pp)
    alone = np.where(alone > 0, alone, gn_pp) + 1e-30
    step_phase = np.where((moved < 0.0) | (moved > 1.0), -g_p / alone, step_phase)
    return np.clip(moved, 0.0, 1.0), phase + step_phase
