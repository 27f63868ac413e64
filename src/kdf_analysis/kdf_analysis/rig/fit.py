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
from kdf_sim.common.validation import InputError
from kdf_sim.rig import model as R

CUT_ORDERS = (1.5, 3.0)
BINS = 180  # over 4 pi of carrier angle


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
        """The recording's length (s): from its first sample to a sample period after its
        last."""
        return float(self.data['time'][-1] - self.data['time'][0]) + 1.0 / self.sample_rate


def recording(data: dict[str, np.ndarray]) -> Recording:
    """A Recording of ``read_rig_bag`` arrays; the set-point schedule from the recorded
    set-point, with breakpoints every 10 ms (it is piecewise linear)."""
    t = data['time'] - data['time'][0] + (data['time'][1] - data['time'][0])
    rate = 1.0 / float(np.median(np.diff(data['time'])))
    stride = max(1, int(round(rate * 0.01)))
    times = np.concatenate(([0.0], t[::stride], [t[-1]]))
    setpoint = np.concatenate(([data['speed_setpoint'][0]], data['speed_setpoint'][::stride],
                               [data['speed_setpoint'][-1]]))
    return Recording(data=dict(data, time=t),
                     schedule=R.SpeedSchedule(times.tolist(), (setpoint / RPM).tolist()),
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

    def model_features(self, signals: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """The model's trace, and its cuts at the measured windows' speeds [window, order]."""
        trace, speed, amplitudes = features(signals['time'], signals['carrier_angle'],
                                            signals['torque_sensor'],
                                            self.mask[:signals['time'].size])
        matched = np.column_stack([np.interp(self.speed, speed, amplitudes[:, j])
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
        result = {'torque_trace': float(np.corrcoef(measured, model)[0, 1]),
                  'synchronous_average': float(np.corrcoef(self.trace, trace)[0, 1])}
        for j, k in enumerate(CUT_ORDERS):
            result[f'order_{k:g}'] = float(np.corrcoef(self.amplitudes[:, j],
                                                       amplitudes[:, j])[0, 1])
        return result


def estimate(rec: Recording, start: R.RigParameters, names: Sequence[str],
             max_evaluations: int = 60,
             progress: Callable[[int, int], None] | None = None) -> tuple[R.RigParameters, dict]:
    """Least squares (trust region, within ``R.BOUNDS``) of the rig parameters ``names`` from
    the model ``start`` to the recording. Returns (fitted RigParameters, report dict) with
    estimates, 95 % intervals from the Jacobian at the solution (residuals taken as
    independent: the intervals are optimistic where they are not), and the correlations."""
    from scipy.optimize import least_squares
    for name in names:
        if name not in R.BOUNDS:
            raise InputError('--fit', f'{name!r} is not a parameter that can be fitted (allowed: '
                                      f'{", ".join(sorted(R.BOUNDS))})')
    comparison = Comparison(rec)
    scale = np.array([max(abs(getattr(start, n)), 1e-12) for n in names])
    lower = np.array([R.BOUNDS[n][0] for n in names]) / scale
    upper = np.array([R.BOUNDS[n][1] for n in names]) / scale
    evaluations = [0]

    def model(x):
        return start.with_values(**{n: float(v) for n, v in zip(names, x * scale, strict=True)})

    def fun(x):
        evaluations[0] += 1
        if progress:
            progress(evaluations[0], max_evaluations)
        return comparison.residuals(simulate(rec, model(x)))

    x0 = np.clip(np.ones(len(names)), lower, upper)
    initial = fun(x0)
    # Relative steps of 1 %: the tooth impacts make the residual slightly rough on finer scales.
    result = least_squares(fun, x0, bounds=(lower, upper), diff_step=1e-2, x_scale=1.0,
                           max_nfev=max_evaluations, method='trf')
    fitted = model(result.x)
    dof = max(result.fun.size - len(names), 1)
    variance = 2 * result.cost / dof
    try:
        covariance = np.linalg.inv(result.jac.T @ result.jac) * variance
        sd = np.sqrt(np.maximum(np.diag(covariance), 0.0)) * scale
    except np.linalg.LinAlgError:
        sd = np.full(len(names), math.inf)
    signals = simulate(rec, fitted)
    report = {
        'fitted': {n: {'estimate': float(getattr(fitted, n)), 'start': float(getattr(start, n)),
                       'sd': float(s), 'ci95': [float(getattr(fitted, n) - 1.96 * s),
                                                float(getattr(fitted, n) + 1.96 * s)],
                       'bounds': list(R.BOUNDS[n])} for n, s in zip(names, sd, strict=True)},
        'cost_start': float(0.5 * initial @ initial), 'cost_final': float(result.cost),
        'evaluations': evaluations[0], 'status': result.message,
        'correlation': comparison.correlations(signals),
    }
    return fitted, report
