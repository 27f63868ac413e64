"""``kdf bench``: the project's speed figures, measured on this machine in one run.

Each benchmark returns rows: what was measured, the figure and its unit, the target, and a
baseline measured in the same run where there is one (with the ratio figure / baseline)."""
import math
import os
import time

import numpy as np


def _best(function, repeats):
    """Best wall time of ``repeats`` calls (s): the least disturbed by the rest of the machine."""
    best = math.inf
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - started)
    return best


def bench_transfer(quick):
    from kdf_sim.engine import HarmonicTorque
    from kdf_sim.transfer import ideal_transfer
    torque = HarmonicTorque(0.0, [(1.5, 200.0, 0.0), (3.0, 60.0, 0.5)])
    seconds = _best(lambda: ideal_transfer(torque.torque, 0.1, 178.0, torque.period, 10001), 5 if quick else 20)
    return [{'name': 'kdf transfer, 10^4 points', 'figure': seconds * 1e3, 'unit': 'ms', 'target': '< 50'}]


def bench_table(quick):
    from kdf_control.table import build_table
    from kdf_sim.designs import I3_DESIGN
    speeds = np.linspace(600, 4000, 10 if quick else 30)
    loads = np.linspace(0, 1, 11)
    workers = min(2, os.cpu_count() or 1)
    both = _best(lambda: build_table(I3_DESIGN, speeds, loads, workers=workers), 1)
    one = _best(lambda: build_table(I3_DESIGN, speeds, loads, workers=1), 1)
    return [{'name': f'lookup table {len(speeds)} x {len(loads)}, {workers} processes', 'figure': both, 'unit': 's',
             'target': '< 30 (30 x 11)', 'baseline': one, 'baseline_name': 'one process',
             'ratio': one / both}]


def bench_orders(quick):
    from kdf_analysis.orders import OrderTracker
    n = 200_000 if quick else 1_000_000
    t = np.arange(n) * 1e-4
    angle = 2000 * math.pi / 30 * t
    value = np.cos(1.5 * angle) + 0.3 * np.cos(3 * angle)
    rows = []
    for chunk in (n, 100):
        tracker = OrderTracker([1.5, 3.0])

        def run():
            for i in range(0, n, chunk):
                tracker.feed(t[i:i + chunk], angle[i:i + chunk], value[i:i + chunk])
        seconds = _best(run, 1)
        rows.append({'name': f'order tracking, 2 orders, chunks of {chunk}', 'figure': n * 2 / seconds / 1e6,
                     'unit': 'M samples x orders / s', 'target': '>= 1'})
    return rows


def bench_sim_model(quick):
    from kdf_sim.drivetrain import RigidDrivetrain
    from kdf_sim.engine import HarmonicTorque
    from kdf_sim.profile import Profile
    model = RigidDrivetrain(HarmonicTorque(180.0, [(1.5, 420.0, 0.0), (3.0, 90.0, 0.0)]), Profile.constant(2000, 1))
    sim_seconds = 0.5 if quick else 2.0
    steps = round(sim_seconds / 2.5e-4)
    seconds = _best(lambda: [model.step(2.5e-4) for _ in range(steps)], 1)
    return [{'name': 'sim model (rigid SMF, RK4 2.5e-4 s), real-time factor', 'figure': sim_seconds / seconds,
             'unit': 'sim s / wall s', 'target': '>= 100 (KDF drivetrain, issue 4)'}]


BENCHMARKS = (bench_transfer, bench_table, bench_orders, bench_sim_model)


def run(quick=False, progress=None):
    rows = []
    for i, benchmark in enumerate(BENCHMARKS):
        rows.extend(benchmark(quick))
        if progress:
            progress(i + 1, len(BENCHMARKS))
    return rows


def format_rows(rows):
    lines = [f'{"benchmark":58} {"figure":>12} {"unit":24} {"target":>30} {"baseline":>10} {"ratio":>7}']
    for r in rows:
        baseline = f'{r["baseline"]:.4g}' if 'baseline' in r else '-'
        ratio = f'{r["ratio"]:.2f}' if 'ratio' in r else '-'
        lines.append(f'{r["name"]:58} {r["figure"]:12.4g} {r["unit"]:24} {r["target"]:>30} {baseline:>10} {ratio:>7}')
    return '\n'.join(lines)
