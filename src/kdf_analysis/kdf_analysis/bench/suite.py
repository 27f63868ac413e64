"""``kdf bench``: the project's speed figures, measured on this machine in one run.

Each benchmark returns rows: what was measured, the figure and its unit, the target, and a
baseline measured in the same run where there is one (with the ratio figure / baseline)."""
import json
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
    from kdf_sim.models.engine import HarmonicTorque
    from kdf_sim.models.transfer import ideal_transfer
    torque = HarmonicTorque(0.0, [(1.5, 200.0, 0.0), (3.0, 60.0, 0.5)])
    seconds = _best(lambda: ideal_transfer(torque.torque, 0.1, 178.0, torque.period, 10001), 5 if quick else 20)
    return [{'name': 'kdf transfer, 10^4 points', 'figure': seconds * 1e3, 'unit': 'ms', 'target': '< 50'}]


def bench_table(quick):
    from kdf_control.scheduling.table import build_table
    from kdf_sim.models.designs import I3_DESIGN
    speeds = np.linspace(600, 4000, 10 if quick else 30)
    loads = np.linspace(0, 1, 11)
    workers = min(2, os.cpu_count() or 1)
    both = _best(lambda: build_table(I3_DESIGN, speeds, loads, workers=workers), 1)
    one = _best(lambda: build_table(I3_DESIGN, speeds, loads, workers=1), 1)
    return [{'name': f'lookup table {len(speeds)} x {len(loads)}, {workers} processes', 'figure': both, 'unit': 's',
             'target': '< 30 (30 x 11)', 'baseline': one, 'baseline_name': 'one process',
             'ratio': one / both}]


def bench_orders(quick):
    from kdf_analysis.orders.tracker import OrderTracker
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
    # The live node: one sample per message; and the compute latency of a window at 600 rpm
    # and 10 kHz (2000 samples a window): from the sample that completes it to the estimate.
    tracker = OrderTracker([1.5, 3.0], hop_angle=2 * math.pi)
    m = n // 5
    started = time.perf_counter()
    for ti, ai, xi in zip(t[:m].tolist(), angle[:m].tolist(), value[:m].tolist()):
        tracker.feed_sample(ti, ai, xi)
    per_sample = (time.perf_counter() - started) / m
    rows.append({'name': 'order tracking, 2 orders, one sample at a time (live)', 'figure': per_sample * 1e6,
                 'unit': 'us / sample', 'target': '-'})
    slow = 600 * math.pi / 30 * t
    tracker = OrderTracker([1.5, 3.0], hop_angle=2 * math.pi)
    delays = []
    for ti, ai, xi in zip(t[:m].tolist(), slow[:m].tolist(), np.cos(1.5 * slow[:m]).tolist()):
        started = time.perf_counter()
        if tracker.feed_sample(ti, ai, xi):
            delays.append(time.perf_counter() - started)
    rows.append({'name': 'order estimate compute latency, 600 rpm, 10 kHz, median', 'figure': float(np.median(delays)) * 1e3,
                 'unit': 'ms', 'target': '<< 100 (half window)'})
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
    import json
    import subprocess
    import sys

    from kdf_sim.dynamics.steady import MAX_STEP
    model = _kdf_model()
    model.advance(MAX_STEP, 100)  # compiled and warm
    sim_seconds = 1.0 if quick else 5.0
    steps = round(sim_seconds / MAX_STEP)
    seconds = _best(lambda: model.advance(MAX_STEP, steps), 3)
    rtf = sim_seconds / seconds
    baseline_sim = 0.02 if quick else 0.05
    script = ('import json, time; from kdf_analysis.bench.suite import solve_ivp_rtf; '
              f'print(json.dumps(solve_ivp_rtf({baseline_sim})))')
    env = dict(os.environ, NUMBA_DISABLE_JIT='1')
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True, env=env, check=True)
    baseline = json.loads(out.stdout.strip().splitlines()[-1])
    return [{'name': 'KDF drivetrain 2000 rpm full load, compiled RK4 h = 2e-4 s', 'figure': rtf,
             'unit': 'sim s / wall s', 'target': '>= 100, >= 30 x baseline', 'baseline': baseline['rtf'],
             'baseline_name': 'solve_ivp RK45, pure-Python RHS, rtol 1e-6', 'ratio': rtf / baseline['rtf']}]


def solve_ivp_rtf(sim_seconds):
    """Real-time factor of solve_ivp (RK45, rtol 1e-6, atol 1e-9) on the KDF drivetrain's
    right-hand side; run with NUMBA_DISABLE_JIT=1 for a plain-Python right-hand side."""
    from scipy.integrate import solve_ivp
    model = _kdf_model()
    y0 = model.y.copy()
    started = time.perf_counter()
    solve_ivp(lambda t, y: model.derivatives(y), (0.0, sim_seconds), y0, method='RK45', rtol=1e-6, atol=1e-9)
    return {'rtf': sim_seconds / (time.perf_counter() - started)}


def bench_sweep(quick):
    from kdf_sim.dynamics.sweep import DEVICES, rpm_grid, sweep
    speeds = rpm_grid(800, 4000, 9 if quick else 35)
    from kdf_control.scheduling.table import design_lookup
    from kdf_sim.models.designs import builtin_design

    def run():
        lookup = design_lookup(builtin_design('i3_1l0_turbo'), speeds[0], speeds[-1])
        return sweep('i3_1l0_turbo', speeds, [1.0, 0.5], lookup)
    seconds = _best(run, 1)
    return [{'name': f'Fig. 6 sweep {len(speeds)} speeds x {len(DEVICES)} devices x 2 loads (with its table)',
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
    wall = _best(lambda: R.simulate(R.DEFAULT_RIG, schedule, seconds, 5000.0, settle=0.0), 2)
    orders = {}
    for step in (R.STEP, R.STEP / 10):
        signals = R.simulate(R.DEFAULT_RIG, schedule, 0.5, 5000.0, step=step, settle=1.0)
        estimates = track(signals['time'], signals['carrier_angle'], signals['torque_sensor'], [1.5, 3.0, 4.5])
        orders[step] = np.mean([e.amplitudes for e in estimates], axis=0)
    error = float(np.max(np.abs(orders[R.STEP] / orders[R.STEP / 10] - 1.0)))
    return [{'name': f'rig model with backlash, 1100 rpm, RK4 h = {R.STEP:g} s, 5 kHz out', 'figure': seconds / wall,
             'unit': 'sim s / wall s', 'target': '>= 50'},
            {'name': f'rig: orders 1.5/3/4.5 at h = {R.STEP:g} against h / 10', 'figure': error * 100,
             'unit': '% largest difference', 'target': '< 0.1'}]


def bench_estimation(quick):
    """``kdf estimate`` of three parameters on a 10 s noisy recording (2 s at 600 rpm, then
    600 -> 1500 rpm; 5 s, 1 s at 600 rpm with --quick), the recording made with other values;
    the time to the fit and the largest error."""
    import tempfile

    from kdf_analysis.rig import fit as rig_fit
    from kdf_analysis.rig.recording import RigBagWriter, read_rig_bag
    from kdf_sim.rig import model as R
    hidden = R.DEFAULT_RIG.with_values(coupling_stiffness=1.2e4, coupling_damping=3.0, carrier_friction=3.5)
    duration = 5.0 if quick else 10.0
    hold = duration / 5  # the ramp passes the resonance in either length
    schedule = R.SpeedSchedule.ramp(600.0, 1500.0, duration - hold, hold=hold)
    with tempfile.TemporaryDirectory() as folder:
        signals = R.simulate(hidden, schedule, duration, 5000.0, noise=True, seed=1)
        with RigBagWriter(f'{folder}/bag', 'mcap', hidden.eccentricity, hidden.phase) as writer:
            writer.write(signals, hidden.design.geometry.r_pg)
        started = time.perf_counter()
        rec = rig_fit.recording(read_rig_bag(f'{folder}/bag'))
        _, report = rig_fit.estimate(rec, R.DEFAULT_RIG, ['coupling_stiffness', 'coupling_damping', 'carrier_friction'])
        wall = time.perf_counter() - started
    error = max(abs(report['fitted'][n]['estimate'] / getattr(hidden, n) - 1.0) for n in report['fitted'])
    return [{'name': f'kdf estimate, 3 parameters, {duration:g} s bag at 5 kHz', 'figure': wall, 'unit': 's',
             'target': '< 120 (10 s bag)'},
            {'name': 'kdf estimate: largest error of the 3 estimates', 'figure': error * 100, 'unit': '%',
             'target': '-'}]


def bench_graph(quick):
    """The graph in one process (sim, controller, analysis, the main job's monitor of order
    tracks and diagnostics) at 1 kHz of sim time on a steady 2000 rpm: unpaced (the real-time
    factor it reaches) and paced at real time; messages lost on the topics the nodes consume
    (joint_states by the analysis, engine_state by the controller, actuator_command by the
    sim), and the loop latency from a sample leaving the sim to the command answering it
    arriving there (wall time, after the first 0.5 s); the real-time factor from the sim's
    first sample to its last."""
    import subprocess
    import sys
    rows = []
    seconds = 2.0 if quick else 5.0
    # (sample rate, pace, control_rate): 1 kHz both ways; 10 kHz unpaced with the operating
    # point at 1 kHz (every topic at 10 kHz: the three-process rows).
    runs = ((1000, 0.0, 0), (1000, 1.0, 0)) + (() if quick else ((10000, 0.0, 1000),))
    for rate, pace, control_rate in runs:
        duration = seconds if rate == 1000 else 1.0
        # A process of its own: rclpy is initialised once per run.
        script = ('import json; from kdf_analysis.bench.suite import graph_run; '
                  f'print(json.dumps(graph_run({duration}, {pace}, {rate}, {control_rate})))')
        out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True, check=True,
                             env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                                      ROS_DOMAIN_ID=os.environ.get('KDF_BENCH_DOMAIN', '97')))
        summary = json.loads(out.stdout.strip().splitlines()[-1])
        label = (f'graph {rate // 1000} kHz' + (f', operating point at {control_rate // 1000} kHz' if control_rate
                                                 else '') + f' one process {"paced 1x" if pace else "unpaced"}')
        sent = {'joint_states': summary['messages']['drivetrain_torques'], 'engine_state': summary['messages']['/clock'],
                'actuator_command': summary['messages']['/clock']}
        lost = max(sent[t] - summary['messages'][t] for t in sent)
        latency = summary['latency_s']
        target = '< 5' if pace and rate == 1000 else '-'
        rows += [{'name': f'{label}: real-time factor', 'figure': summary['stepping_real_time_factor'],
                  'unit': 'sim s / wall s', 'target': '>= 1' if pace else '-'},
                 {'name': f'{label}: messages lost (worst topic)', 'figure': lost,
                  'unit': f'of {sent["joint_states"]} / {sent["engine_state"]}', 'target': '0' if rate == 1000 else '-'},
                 {'name': f'{label}: loop latency median', 'figure': latency['median'] * 1e3, 'unit': 'ms',
                  'target': target},
                 {'name': f'{label}: loop latency p99', 'figure': latency['p99'] * 1e3, 'unit': 'ms', 'target': target}]
    return rows


def graph_run(seconds, pace, rate=1000, control_rate=0):
    """One run of the in-process graph (controller in its default mode, off: it answers every
    sample all the same) for ``bench_graph``."""
    from kdf_analysis.graph import inprocess as graph
    defaults = {'profile.time': [0.0], 'profile.speed_rpm': [2000.0], 'profile.load': [1.0], 'duration': seconds,
                'real_time_factor': pace, 'publish_rate': float(rate), 'control_rate': float(control_rate)}
    _, summary = graph.run(['kdf-bench'], defaults, progress=False)
    return {k: summary[k] for k in ('stepping_real_time_factor', 'messages', 'latency_s')}


LOG_FIGURES = {
    'published': r'(\d+) samples published', 'controls': r'\((\d+) with the operating point\)',
    'answered': r'\((\d+) answering a sample\)',
    'median': r'latency median ([\d.]+) ms', 'p99': r'p99 ([\d.]+) ms', 'pace': r'real-time factor ([\d.]+)',
    'analysed': r'(\d+) samples received', 'controlled': r'(\d+) engine_state received',
    'held': r'(\d+) held for the actuators',
}


def bench_graph_processes(quick):
    """The graph as three processes (``kdf node sim|control|analysis``, the way a rig runs it)
    at 1 kHz unpaced and paced, and at 10 kHz unpaced: real-time factor, messages lost on the
    consumed topics, loop latency (all from the nodes' own counts, logged when they stop), CPU
    time and peak memory of each process."""
    rows = []
    seconds = 2.0 if quick else 5.0
    # (sample rate, pace, control_rate): at 10 kHz with every topic at the sample rate, and with
    # the operating point (engine_state, actuator_state, /clock) at 1 kHz, unpaced and paced
    # (where the sim cannot keep the pace, the factor it reaches).
    runs = ((1000, 1.0, 0),) if quick else ((1000, 0.0, 0), (1000, 1.0, 0), (10000, 0.0, 0), (10000, 0.0, 1000),
                                           (10000, 1.0, 1000))
    for rate, pace, control_rate in runs:
        duration = seconds if rate == 1000 else max(1.0, seconds / 2.5)
        run = graph_processes(rate, pace, duration, control_rate=control_rate)
        control = f', operating point at {control_rate // 1000} kHz' if control_rate else ''
        rows += graph_rows(f'graph {rate // 1000} kHz{control} three processes {"paced 1x" if pace else "unpaced"}',
                           run, '0' if rate == 1000 and pace else '-', '>= 1' if pace else '-')
    return rows


def soak(seconds, progress=None, out='kdf-soak'):
    """The three-process graph paced at 1 kHz for ``seconds``: the rows of bench_graph_processes
    and each process's resident memory growth from the first tenth of the run to its middle
    and from the middle to the end (a leak grows in both halves; a warm-up only in the first).
    Writes the resident memory over time to OUT.csv and OUT.png."""
    from kdf_analysis.plots import memory_plot
    run = graph_processes(1000, 1.0, seconds, progress)
    rows = graph_rows(f'soak {seconds:g} s, graph 1 kHz three processes paced 1x', run, '0', '>= 1')
    samples = run['rss']
    names = ('sim', 'control', 'analysis')
    with open(f'{out}.csv', 'w', encoding='utf-8') as stream:
        stream.write('time_s,' + ','.join(f'{name}_rss_mb' for name in names) + '\n')
        for t, rss in samples:
            stream.write(f'{t:.1f},' + ','.join(f'{rss[name]:.2f}' for name in names) + '\n')
    memory_plot(samples, names, f'kdf bench --soak {seconds:g}: resident memory, three processes paced at 1 kHz',
                f'{out}.png')

    def at(fraction):
        return next((r for t, r in samples if t >= fraction * seconds), samples[-1][1]) if samples else {}
    early, middle, late = at(0.1), at(0.5), samples[-1][1] if samples else {}
    for name in names:
        first = middle.get(name, math.nan) - early.get(name, math.nan)
        rows.append({'name': f'soak: {name} resident memory, {0.5 * seconds:g} s -> the end',
                     'figure': late.get(name, math.nan) - middle.get(name, math.nan),
                     'unit': f'MB growth ({0.1 * seconds:g} s -> {0.5 * seconds:g} s: {first:+.1f}; '
                             f'{early.get(name, math.nan):.1f} -> {late.get(name, math.nan):.1f})',
                     'target': '~0'})
    return rows


def graph_rows(label, run, lost_target, pace_target):
    figures, lost, cpu, peak = run['figures'], run['lost'], run['cpu'], run['peak']
    return [{'name': f'{label}: real-time factor', 'figure': figures.get('pace', math.nan),
             'unit': 'sim s / wall s', 'target': pace_target},
            {'name': f'{label}: messages lost (worst topic)', 'figure': max(lost.values()),
             'unit': f'of {figures["published"]:.0f} / {figures["controls"]:.0f} ({lost["analysed"]:.0f} / '
                     f'{lost["controlled"]:.0f} / {lost["answered"]:.0f}; {figures.get("held", 0.0):.0f} held)',
             'target': lost_target},
            {'name': f'{label}: loop latency median / p99', 'figure': figures.get('p99', math.nan),
             'unit': f'ms p99 (median {figures.get("median", math.nan):.2f})', 'target': '-'},
            {'name': f'{label}: CPU s sim / control / analysis', 'figure': cpu['sim'],
             'unit': f's ({cpu["control"]:.1f} / {cpu["analysis"]:.1f})', 'target': '-'},
            {'name': f'{label}: peak memory sim / control / analysis', 'figure': peak['sim'],
             'unit': f'MB ({peak["control"]:.0f} / {peak["analysis"]:.0f})', 'target': '-'}]


def graph_processes(rate, pace, duration, progress=None, control_rate=0):
    """Runs ``kdf node control``, ``kdf node analysis`` and a ``kdf node sim`` of ``duration`` s
    at ``rate`` Hz (paced at ``pace``, 0 unpaced) that waits for the other two; returns the
    nodes' logged figures, losses per consumer, CPU s, peak and sampled resident memory (MB)."""
    import re
    import signal
    import subprocess
    import sys
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ.get('KDF_BENCH_DOMAIN', '97'))
    kdf = [sys.executable, '-m', 'kdf_analysis.app.main', 'node']
    listeners = {name: subprocess.Popen(kdf + [name], env=env, stderr=subprocess.PIPE, text=True)
                 for name in ('control', 'analysis')}
    sim = subprocess.Popen(kdf + ['sim', '--ros-args', '-p', f'publish_rate:={rate:.1f}', '-p',
                                  f'duration:={duration}', '-p', f'real_time_factor:={pace}', '-p',
                                  f'control_rate:={control_rate:.1f}', '-p', 'wait_subscribers:=1.0'],
                           env=env, stderr=subprocess.PIPE, text=True)
    processes = {'sim': sim, **listeners}
    peak = {name: 0.0 for name in processes}
    rss, begun = [], time.monotonic()
    started = _children_cpu()
    while sim.poll() is None:  # reaps the sim: its CPU is what the children's count grew by
        for name, process in processes.items():
            peak[name] = max(peak[name], _memory(process.pid, 'VmHWM'))
        rss.append((time.monotonic() - begun, {name: _memory(p.pid, 'VmRSS') for name, p in processes.items()}))
        if progress:
            progress(min(time.monotonic() - begun, duration), duration)
        time.sleep(0.2 if duration < 60 else 5.0)
    time.sleep(1.0)  # the last samples
    logs, cpu = {}, {'sim': _children_cpu() - started}
    for name, process in processes.items():
        peak[name] = max(peak[name], _memory(process.pid, 'VmHWM'))
        before = _children_cpu()
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
        logs[name] = process.communicate(timeout=60)[1]
        if name != 'sim':
            cpu[name] = _children_cpu() - before
    figures = {}
    for text in logs.values():
        for key, pattern in LOG_FIGURES.items():
            found = re.search(pattern, text)
            if found:
                figures[key] = float(found.group(1))
    # The engine states a starting controller holds while it waits for the actuators' state
    # are not answered on purpose: not lost.
    sent = {'analysed': figures.get('published', 0.0), 'controlled': figures.get('controls', 0.0),
            'answered': figures.get('controls', 0.0) - figures.get('held', 0.0)}
    lost = {k: sent[k] - figures.get(k, 0.0) for k in sent}
    return {'figures': figures, 'lost': lost, 'cpu': cpu, 'peak': peak, 'rss': rss}


def _memory(pid, field):
    """A memory figure (MB) of a running process from /proc (Linux): VmHWM the peak resident,
    VmRSS the resident now; 0 where unknown."""
    try:
        with open(f'/proc/{pid}/status', encoding='ascii') as status:
            for line in status:
                if line.startswith(field + ':'):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


def _children_cpu():
    import resource
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


BENCHMARKS = (bench_transfer, bench_table, bench_orders, bench_integrator, bench_sweep, bench_rig, bench_estimation,
              bench_graph, bench_graph_processes)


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
