"""The benchmarks of the computations without ROS: the design tools, order tracking, the
drivetrain integrator, the Fig. 6 sweep, the rig model and the fit of its parameters."""
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np


def best_time(function, repeats):
    """Best wall time of ``repeats`` calls (s): the least disturbed by the rest of the machine."""
    best = math.inf
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - started)
    return best


def bench_transfer(quick):
    from kdf_sim.models.engine import HarmonicTorque
    from kdf_sim.models.transfer import ideal_transfer
    torque = HarmonicTorque(0.0, [(1.5, 200.0, 0.0), (3.0, 60.0, 0.5)])
    seconds = best_time(lambda: ideal_transfer(torque.torque, 0.1, 178.0, torque.period, 10001),
                        5 if quick else 20)
    return [{'name': 'kdf transfer, 10^4 points', 'figure': seconds * 1e3, 'unit': 'ms',
             'target': '< 50'}]


def bench_table(quick):
    from kdf_control.scheduling.table import build_table
    from kdf_sim.models.designs import I3_DESIGN
    speeds = np.linspace(600, 4000, 10 if quick else 30)
    loads = np.linspace(0, 1, 11)
    workers = min(2, os.cpu_count() or 1)
    both = best_time(lambda: build_table(I3_DESIGN, speeds, loads, workers=workers), 1)
    one = best_time(lambda: build_table(I3_DESIGN, speeds, loads, workers=1), 1)
    return [{'name': f'lookup table {len(speeds)} x {len(loads)}, {workers} processes',
             'figure': both, 'unit': 's', 'target': '< 30 (30 x 11)', 'baseline': one,
             'baseline_name': 'one process', 'ratio': one / both}]


def bench_orders(quick):
    from kdf_analysis.orders.tracker import OrderTracker
    n = 200_000 if quick else 1_000_000
    t = np.arange(n) * 1e-4
    angle = 2000 * math.pi / 30 * t
    value = np.cos(1.5 * angle) + 0.3 * np.cos(3 * angle)
    rows = []
    for chunk in (n, 100):
        tracker = OrderTracker([1.5, 3.0])

        def run(tracker=tracker, chunk=chunk):
            for i in range(0, n, chunk):
                tracker.feed(t[i:i + chunk], angle[i:i + chunk], value[i:i + chunk])
        seconds = best_time(run, 1)
        rows.append({'name': f'order tracking, 2 orders, chunks of {chunk}',
                     'figure': n * 2 / seconds / 1e6, 'unit': 'M samples x orders / s',
                     'target': '>= 1'})
    # The live node: one sample per message; and the compute latency of a window at 600 rpm
    # and 10 kHz (2000 samples a window): from the sample that completes it to the estimate.
    tracker = OrderTracker([1.5, 3.0], hop_angle=2 * math.pi)
    m = n // 5
    started = time.perf_counter()
    for ti, ai, xi in zip(t[:m].tolist(), angle[:m].tolist(), value[:m].tolist(), strict=True):
        tracker.feed_sample(ti, ai, xi)
    per_sample = (time.perf_counter() - started) / m
    rows.append({'name': 'order tracking, 2 orders, one sample at a time (live)',
                 'figure': per_sample * 1e6, 'unit': 'us / sample', 'target': '-'})
    slow = 600 * math.pi / 30 * t
    tracker = OrderTracker([1.5, 3.0], hop_angle=2 * math.pi)
    delays = []
    for ti, ai, xi in zip(t[:m].tolist(), slow[:m].tolist(), np.cos(1.5 * slow[:m]).tolist(),
                          strict=True):
        started = time.perf_counter()
        if tracker.feed_sample(ti, ai, xi):
            delays.append(time.perf_counter() - started)
    rows.append({'name': 'order estimate compute latency, 600 rpm, 10 kHz, median',
                 'figure': float(np.median(delays)) * 1e3, 'unit': 'ms',
                 'target': '<< 100 (half window)'})
    return rows


def _kdf_model():
    from kdf_sim.common.units import RPM
    from kdf_sim.dynamics.drivetrain import build_drivetrain
    from kdf_sim.models.designs import I3_DESIGN
    from kdf_sim.models.engines import builtin_engine
    model = build_drivetrain(builtin_engine('i3_1l0_turbo'), 'kdf', I3_DESIGN)
    speed = 2000 * RPM
    model.set_operating_point(speed, 1.0)
    model.set_actuators(0.0016, 1.66)
    model.start(speed)
    return model


def bench_integrator(quick):
    """The KDF drivetrain at 2000 rpm, full load: compiled fixed-step RK4 against
    scipy's solve_ivp (RK45) on the same right-hand side run as plain Python (numba's JIT
    off, in a subprocess), both to the same main-order result."""
    from kdf_sim.dynamics.steady import MAX_STEP
    model = _kdf_model()
    model.advance(MAX_STEP, 100)  # compiled and warm
    sim_seconds = 1.0 if quick else 5.0
    steps = round(sim_seconds / MAX_STEP)
    seconds = best_time(lambda: model.advance(MAX_STEP, steps), 3)
    rtf = sim_seconds / seconds
    baseline_sim = 0.02 if quick else 0.05
    script = ('import json, time; from kdf_analysis.bench.compute import solve_ivp_rtf; '
              f'print(json.dumps(solve_ivp_rtf({baseline_sim})))')
    env = dict(os.environ, NUMBA_DISABLE_JIT='1')
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True, env=env,
                         check=True)
    baseline = json.loads(out.stdout.strip().splitlines()[-1])
    return [{'name': 'KDF drivetrain 2000 rpm full load, compiled RK4 h = 2e-4 s', 'figure': rtf,
             'unit': 'sim s / wall s', 'target': '>= 100, >= 30 x baseline',
             'baseline': baseline['rtf'],
             'baseline_name': 'solve_ivp RK45, pure-Python RHS, rtol 1e-6',
             'ratio': rtf / baseline['rtf']}]


def solve_ivp_rtf(sim_seconds):
    """Real-time factor of solve_ivp (RK45, rtol 1e-6, atol 1e-9) on the KDF drivetrain's
    right-hand side; run with NUMBA_DISABLE_JIT=1 for a plain-Python right-hand side."""
    from scipy.integrate import solve_ivp
    model = _kdf_model()
    y0 = model.y.copy()
    started = time.perf_counter()
    solve_ivp(lambda t, y: model.derivatives(y), (0.0, sim_seconds), y0, method='RK45',
              rtol=1e-6, atol=1e-9)
    return {'rtf': sim_seconds / (time.perf_counter() - started)}


def bench_sweep(quick):
    from kdf_control.scheduling.table import design_lookup
    from kdf_sim.dynamics.sweep import DEVICES, Powertrain, rpm_grid, sweep
    from kdf_sim.models.designs import builtin_design
    speeds = rpm_grid(800, 4000, 9 if quick else 35)

    def run():
        lookup = design_lookup(builtin_design('i3_1l0_turbo'), speeds[0], speeds[-1])
        return sweep(Powertrain.builtin('i3_1l0_turbo'), speeds, [1.0, 0.5], lookup)
    seconds = best_time(run, 1)
    return [{'name': f'Fig. 6 sweep {len(speeds)} speeds x {len(DEVICES)} devices x 2 loads '
                     '(with its table)',
             'figure': seconds, 'unit': 's', 'target': '< 20 (35 speeds)'}]


def bench_rig(quick):
    """The rig model with backlash at 1100 rpm (its resonance, the tooth contact opening and
    closing about a thousand times a second), recorded at 5 kHz: real-time factor at the
    default step, and the step's error on the torque's orders against a 10x finer step."""
    from kdf_analysis.orders.tracker import track
    from kdf_sim.rig import model as R
    schedule = R.SpeedSchedule([0.0], [1100.0])
    R.simulate(R.DEFAULT_RIG, schedule, 0.01, 5000.0, settle=0.0)  # compiled
    seconds = 2.0 if quick else 5.0
    wall = best_time(lambda: R.simulate(R.DEFAULT_RIG, schedule, seconds, 5000.0, settle=0.0), 2)
    orders = {}
    for step in (R.STEP, R.STEP / 10):
        signals = R.simulate(R.DEFAULT_RIG, schedule, 0.5, 5000.0, step=step, settle=1.0)
        estimates = track(signals['time'], signals['carrier_angle'], signals['torque_sensor'],
                          [1.5, 3.0, 4.5])
        orders[step] = np.mean([e.amplitudes for e in estimates], axis=0)
    error = float(np.max(np.abs(orders[R.STEP] / orders[R.STEP / 10] - 1.0)))
    return [{'name': f'rig model with backlash, 1100 rpm, RK4 h = {R.STEP:g} s, 5 kHz out',
             'figure': seconds / wall, 'unit': 'sim s / wall s', 'target': '>= 50'},
            {'name': f'rig: orders 1.5/3/4.5 at h = {R.STEP:g} against h / 10',
             'figure': error * 100, 'unit': '% largest difference', 'target': '< 0.1'}]


def bench_estimation(quick):
    """``kdf estimate`` of three parameters on a 10 s noisy recording (2 s at 600 rpm, then
    600 -> 1500 rpm; 5 s, 1 s at 600 rpm with --quick), the recording made with other values;
    the time to the fit and the largest error."""
    from kdf_analysis.rig import fit as rig_fit
    from kdf_analysis.rig.recording import RigBagWriter, read_rig_bag
    from kdf_sim.rig import model as R
    hidden = R.DEFAULT_RIG.with_values(coupling_stiffness=1.2e4, coupling_damping=3.0,
                                       carrier_friction=3.5)
    duration = 5.0 if quick else 10.0
    hold = duration / 5  # the ramp passes the resonance in either length
    schedule = R.SpeedSchedule.ramp(600.0, 1500.0, duration - hold, hold=hold)
    with tempfile.TemporaryDirectory() as folder:
        signals = R.simulate(hidden, schedule, duration, 5000.0, noise=True, seed=1)
        with RigBagWriter(f'{folder}/bag', 'mcap', hidden.eccentricity, hidden.phase) as writer:
            writer.write(signals, hidden.design.geometry.r_pg)
        started = time.perf_counter()
        rec = rig_fit.recording(read_rig_bag(f'{folder}/bag'))
        _, report = rig_fit.estimate(rec, R.DEFAULT_RIG, ['coupling_stiffness',
                                                          'coupling_damping', 'carrier_friction'])
        wall = time.perf_counter() - started
    error = max(abs(report['fitted'][n]['estimate'] / getattr(hidden, n) - 1.0)
                for n in report['fitted'])
    return [{'name': f'kdf estimate, 3 parameters, {duration:g} s bag at 5 kHz', 'figure': wall,
             'unit': 's', 'target': '< 120 (10 s bag)'},
            {'name': 'kdf estimate: largest error of the 3 estimates', 'figure': error * 100,
             'unit': '%', 'target': '-'}]
