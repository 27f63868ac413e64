"""Rig model against a rig recording (pure; no rclpy): the model run with the recording's
set-point and mechanism setting, the comparison on time traces and on order cuts, and the
fit of chosen parameters within physical bounds (paper section 5: "System parameters have
been optimized within physically realistic boundaries").

The comparison has two parts, each made independent of the start of the record:
- trace: the torque-sensor torque averaged synchronously over the carrier angle (bins over
  one 720-degree cycle) along the first part of the record at a constant set-point;
- cuts: the 1.5th and 3rd order of the torque-sensor torque over the speed where the
  set-point ramps.
Each part's residual is scaled by its measured RMS and its number of points, so both weigh
alike whatever their size."""
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from kdf_analysis.orders.tracker import track
from kdf_sim.common.units import CYCLE, RPM
from kdf_sim.common.validation import InputError, integer, shown
from kdf_sim.rig import model as R

CUT_ORDERS = (1.5, 3.0)
BINS = 180  # over 4 pi of carrier angle
MAX_EVALUATIONS = 10_000  # model runs of one fit


@dataclass
class Recording:
    """What a fit needs of a rig recording: the samples (``read_rig_bag``) and the operation
    it ran: the set-point as a schedule, eccentricity and phase, the sample rate."""
    data: dict[str, np.ndarray]
    schedule: R.SpeedSchedule
    eccentricity: float
    phase: float
    sample_rate: float

    @property
    def duration(self) -> float:
        """The recording's length (s): its samples' periods (from a period before its first
        sample to its last), so that the model run as long has as many samples."""
        return self.data['time'].size / self.sample_rate


def recording(data: dict[str, np.ndarray]) -> Recording:
    """A Recording of ``read_rig_bag`` arrays; the set-point schedule from the recorded
    set-point, with breakpoints every 10 ms (it is piecewise linear)."""
    t = data['time'] - data['time'][0] + (data['time'][1] - data['time'][0])
    # Within the model's rates (read_rig_bag allows the rounding of the stamps).
    rate = min(max(1.0 / float(np.median(np.diff(data['time']))), 10.0), 1e6)
    stride = max(1, int(round(rate * 0.01)))
    times = np.concatenate(([0.0], t[::stride], [t[-1]]))
    setpoint = np.concatenate(([data['speed_setpoint'][0]], data['speed_setpoint'][::stride],
                               [data['speed_setpoint'][-1]]))
    # Within the model's speeds (read_rig_bag allows the rounding of a ramp's end).
    setpoint = np.clip(setpoint / RPM, 30.0, 6000.0)
    return Recording(data=dict(data, time=t),
                     schedule=R.SpeedSchedule(times.tolist(), setpoint.tolist()),
                     eccentricity=float(np.median(data['eccentricity'])),
                     phase=float(np.median(data['phase'])), sample_rate=rate)


def hold_mask(rec: Recording) -> np.ndarray:
    """Samples of the first constant set-point (after 0.2 s): where the trace is compared."""
    setpoint = rec.data['speed_setpoint']
    constant = np.abs(setpoint - setpoint[0]) < 1e-6 * max(abs(setpoint[0]), 1.0)
    end = int(np.argmin(constant)) if not constant.all() else constant.size
    mask = np.zeros(setpoint.size, dtype=bool)
    mask[int(0.2 * rec.sample_rate):end] = True
    angle = rec.data['carrier_angle'][mask]
    if angle.size < 2 or angle[-1] - angle[0] < 3 * CYCLE:
        raise InputError('BAG', 'the recording needs a constant set-point of at least three '
                                'engine cycles at its start (kdf rig holds 600 rpm for 2 s)')
    return mask


def synchronous_average(angle: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """Mean of ``torque`` in BINS bins of the carrier angle modulo one cycle (4 pi)."""
    bins = np.floor(np.mod(angle, CYCLE) / CYCLE * BINS).astype(int) % BINS
    counts = np.bincount(bins, minlength=BINS)
    sums = np.bincount(bins, weights=torque, minlength=BINS)
    return sums / np.maximum(counts, 1)


def cuts(time: np.ndarray, angle: np.ndarray,
         torque: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(speed rpm, amplitudes [window, order]) of the CUT_ORDERS of the torque over angle."""
    estimates = track(time, angle, torque, list(CUT_ORDERS), CYCLE, CYCLE / 2)
    if not estimates:
        return np.zeros(0), np.zeros((0, len(CUT_ORDERS)))
    return (np.array([e.speed / RPM for e in estimates]),
            np.array([e.amplitudes for e in estimates]))


def features(time: np.ndarray, angle: np.ndarray, torque: np.ndarray,
             mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The trace (synchronous average over the hold ``mask``) and the cuts over the rest:
    (trace, speed rpm, amplitudes [window, order])."""
    ramp = ~mask
    ramp[:int(np.argmax(mask))] = False
    speed, amplitudes = cuts(time[ramp], angle[ramp], torque[ramp])
    return synchronous_average(angle[mask], torque[mask]), speed, amplitudes


def simulate(rec: Recording, rig: R.RigParameters, step: float = R.STEP,
             settle: float = 1.0) -> dict[str, np.ndarray]:
    """The rig model run as the recording ran (its schedule, e and phase, duration, rate)."""
    rig = rig.with_values(eccentricity=rec.eccentricity, phase=rec.phase)
    return R.simulate(rig, rec.schedule, rec.duration, rec.sample_rate, step, settle)


class Comparison:
    """The measured features of a recording, and the residuals of a model run against them."""

    def __init__(self, rec: Recording):
        self.rec = rec
        self.mask = hold_mask(rec)
        d = rec.data
        self.trace, self.speed, self.amplitudes = features(
            d['time'], d['carrier_angle'], d['torque_sensor_torque'], self.mask)
        if self.speed.size < 4:
            raise InputError('BAG', 'the recording needs a set-point ramp after its hold for the '
                                    f'order cuts (got {self.speed.size} windows)')
        self.trace_scale = float(np.sqrt(np.mean(self.trace ** 2)) * math.sqrt(self.trace.size))
        self.cut_scale = float(np.sqrt(np.mean(self.amplitudes ** 2))
                               * math.sqrt(self.amplitudes.size))
        for part, size in (('hold', self.trace_scale), ('ramp', self.cut_scale)):
            if not size > 0.0:
                raise InputError('/rig/measurements.torque_sensor_torque',
                                 f'is zero over the {part} of the recording: nothing to fit')
        self.size = self.trace.size + self.amplitudes.size

    def model_features(self, signals: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """The model's trace, and its cuts at the measured windows' speeds [window, order]."""
        trace, speed, amplitudes = features(signals['time'], signals['carrier_angle'],
                                            signals['torque_sensor'],
                                            self.mask[:signals['time'].size])
        order = np.argsort(speed, kind='stable')  # a ramp down: np.interp needs rising speeds
        matched = np.column_stack([np.interp(self.speed, speed[order], amplitudes[order, j])
                                   for j in range(len(CUT_ORDERS))])
        return trace, matched

    def residuals(self, signals: dict[str, np.ndarray]) -> np.ndarray:
        """The scaled residuals of trace and cuts, one vector (the least-squares objective)."""
        trace, amplitudes = self.model_features(signals)
        return np.concatenate([(trace - self.trace) / self.trace_scale,
                               ((amplitudes - self.amplitudes) / self.cut_scale).ravel()])

    def correlations(self, signals: dict[str, np.ndarray]) -> dict[str, float]:
        """Pearson correlation of model and measurement: the torque over the hold (the model
        taken at the measured carrier angles) and each order cut."""
        d = self.rec.data
        measured = d['torque_sensor_torque'][self.mask]
        model = np.interp(d['carrier_angle'][self.mask], signals['carrier_angle'],
                          signals['torque_sensor'])
        trace, amplitudes = self.model_features(signals)
        result = {'torque_trace': correlation(measured, model),
                  'synchronous_average': correlation(self.trace, trace)}
        for j, k in enumerate(CUT_ORDERS):
            result[f'order_{k:g}'] = correlation(self.amplitudes[:, j], amplitudes[:, j])
        return result


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson's correlation of ``a`` and ``b``; NaN (without a warning) where one of them is
    constant or empty."""
    if a.size < 2 or np.ptp(a) == 0.0 or np.ptp(b) == 0.0:
        return math.nan
    with np.errstate(all='ignore'):
        return float(np.corrcoef(a, b)[0, 1])


class _Budget(Exception):
    """The model runs that ``estimate`` may do are done."""


class _Runs:
    """The residuals of model runs at scaled parameter vectors ``x`` (the rig parameters are
    ``x * scale``), counted against the budget, and their Jacobian by forward differences of
    relative steps of 1 % (scipy's ``diff_step=1e-2``, turned back at an upper bound) from the
    runs kept. A run that diverges gives NaN residuals, which the trust region steps back
    from. The last Jacobian is kept with its point: where the fit stands."""

    def __init__(self, comparison: 'Comparison', start: R.RigParameters, names: list[str],
                 scale: np.ndarray, upper: np.ndarray, budget: int,
                 progress: Callable[[int, int], None] | None):
        self.comparison, self.start, self.names, self.scale = comparison, start, names, scale
        self.upper, self.budget, self.progress = upper, budget, progress
        self.count = 0
        self.kept: dict[bytes, tuple[np.ndarray, dict | None]] = {}
        self.last: tuple[np.ndarray, np.ndarray, np.ndarray, dict | None] | None = None

    def model(self, x: np.ndarray) -> R.RigParameters:
        return self.start.with_values(**{n: float(v) for n, v in
                                         zip(self.names, x * self.scale, strict=True)})

    def run(self, x: np.ndarray) -> tuple[np.ndarray, dict | None]:
        """(residuals, signals or None if the model diverged) at ``x``."""
        key = np.asarray(x, dtype=float).tobytes()
        if key in self.kept:
            return self.kept[key]
        if self.count >= self.budget:
            raise _Budget
        self.count += 1
        if self.progress:
            self.progress(self.count, self.budget)
        try:
            signals = simulate(self.comparison.rec, self.model(x))
            result = self.comparison.residuals(signals), signals
        except R.Diverged:
            result = np.full(self.comparison.size, math.nan), None
        self.kept = {k: v for k, v in list(self.kept.items())[-2 * len(self.names) - 2:]}
        self.kept[key] = result
        return result

    def residuals(self, x: np.ndarray) -> np.ndarray:
        return self.run(x)[0]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        f, signals = self.run(x)
        columns = []
        for i in range(x.size):
            h = 1e-2 * max(1.0, abs(x[i]))
            moved = x.copy()
            moved[i] = x[i] + h if x[i] + h <= self.upper[i] else x[i] - h
            shifted = self.residuals(moved)
            columns.append((shifted - f) / (moved[i] - x[i]) if np.isfinite(shifted).all()
                           else np.zeros_like(f))
        jac = np.column_stack(columns)
        self.last = (x.copy(), f, jac, signals)
        return jac


def check_fit(names: Sequence[str], max_evaluations: object) -> int:
    """The budget of model runs; InputError for a parameter that cannot be fitted, one given
    twice, or a budget outside ``[parameters + 1, MAX_EVALUATIONS]`` (a fit needs a run at the
    start and one per parameter for the first Jacobian)."""
    for name in names:
        if name not in R.BOUNDS:
            raise InputError('--fit', f'{shown(name)} is not a parameter that can be fitted '
                                      f'(allowed: {", ".join(sorted(R.BOUNDS))})')
        if names.count(name) > 1:
            raise InputError('--fit', f'{shown(name)} is given twice: give each parameter once')
    return integer('--max-evaluations', max_evaluations, len(names) + 1, MAX_EVALUATIONS,
                   'model runs')


def estimate(rec: Recording, start: R.RigParameters, names: Sequence[str],
             max_evaluations: int = 60,
             progress: Callable[[int, int], None] | None = None) -> tuple[R.RigParameters, dict]:
    """Least squares (trust region, within ``R.BOUNDS``) of the rig parameters ``names`` from
    the model ``start`` to the recording, in ``max_evaluations`` model runs at most (Jacobian
    runs included). Returns (fitted RigParameters, report dict) with estimates, 95 % intervals
    from the Jacobian at the solution (residuals taken as independent: the intervals are
    optimistic where they are not), whether each parameter is identifiable from this
    recording (``intervals``), and the correlations. InputError for the names and the budget
    (``check_fit``) and for a model that diverges at the start."""
    from scipy.optimize import least_squares
    names = list(names)
    budget = check_fit(names, max_evaluations)
    comparison = Comparison(rec)
    values = np.array([float(getattr(start, n)) for n in names])
    spans = np.array([R.BOUNDS[n][1] - R.BOUNDS[n][0] for n in names])
    # Steps relative to the start value; from a start at (or next to) zero, to its range.
    scale = np.where(np.abs(values) >= 1e-6 * spans, np.abs(values), 1e-3 * spans)
    lower = np.array([R.BOUNDS[n][0] for n in names]) / scale
    upper = np.array([R.BOUNDS[n][1] for n in names]) / scale
    runs = _Runs(comparison, start, names, scale, upper, budget, progress)
    x0 = np.clip(values / scale, lower, upper)
    initial, signals = runs.run(x0)
    if signals is None:
        raise InputError('--params', f'the rig model diverges at the start values (step '
                                     f'{R.STEP:g} s): start from other parameters')
    status = 'stopped at --max-evaluations model runs'
    try:
        result = least_squares(runs.residuals, x0, jac=runs.jacobian, bounds=(lower, upper),
                               x_scale=1.0, max_nfev=budget, method='trf')
        status = result.message
    except _Budget:
        if runs.last is None:
            raise InputError('--max-evaluations', f'{budget} model runs end the fit before its '
                                                  'first step') from None
    x, f, jac, signals = runs.last
    fitted = runs.model(x)
    dof = max(f.size - len(names), 1)
    sd, why = intervals(jac, float(f @ f) / dof, x, names)
    report = {
        'fitted': {n: parameter(getattr(fitted, n), getattr(start, n), sd[i] * scale[i], n,
                                why[i]) for i, n in enumerate(names)},
        'identifiable': all(w is None for w in why),
        'cost_start': float(0.5 * initial @ initial), 'cost_final': float(0.5 * f @ f),
        'evaluations': runs.count, 'status': status,
        'correlation': comparison.correlations(signals),
    }
    return fitted, report


def parameter(estimate: float, start: float, sd: float, name: str, why: str | None) -> dict:
    """A fitted parameter in the report: ``sd`` and ``ci95`` None where there is no interval
    (``sd`` NaN), ``identifiable`` and ``why`` it is not (None if it is)."""
    interval = math.isfinite(sd)
    return {'estimate': float(estimate), 'start': float(start),
            'sd': float(sd) if interval else None,
            'ci95': ([float(estimate - 1.96 * sd), float(estimate + 1.96 * sd)] if interval
                     else None),
            'bounds': list(R.BOUNDS[name]), 'identifiable': why is None, 'why': why}


def intervals(jac: np.ndarray, variance: float, x: np.ndarray,
              names: Sequence[str]) -> tuple[np.ndarray, list[str | None]]:
    """(standard deviations of ``x`` from the Jacobian ``jac`` and the residual ``variance``,
    NaN where there is none; why each parameter of ``names`` is not identifiable, or None).
    A parameter without effect (its column zero) or that the Jacobian cannot tell apart from
    others (a combination of their columns, to 1e-8 of the largest singular value) has no
    interval; one whose 95 % interval is wider than its estimate is not determined either."""
    n = jac.shape[1]
    kept = list(range(n))
    why: list[str | None] = [None] * n
    while kept:
        sub = jac[:, kept]
        if not np.isfinite(sub).all():
            for i in kept:
                why[i] = 'the model diverges around it'
            kept = []
            break
        _, singular, vt = np.linalg.svd(sub, full_matrices=False)
        if singular[-1] > 1e-8 * singular[0]:
            break
        weights = np.abs(vt[-1])
        order = [kept[j] for j in np.argsort(-weights) if weights[j] > 1e-3]
        worst = order[0]
        others = ', '.join(names[j] for j in order[1:])
        why[worst] = (f'cannot be told apart from {others} in this recording' if others else
                      'has no effect on the model in this recording')
        kept.remove(worst)
    sd = np.full(n, math.nan)
    if kept:
        sub = jac[:, kept]
        sd[kept] = np.sqrt(np.maximum(np.diag(np.linalg.inv(sub.T @ sub)), 0.0) * variance)
    for i in kept:
        if 1.96 * sd[i] >= abs(x[i]):
            why[i] = 'its 95 % interval is wider than the estimate'
    return sd, why
