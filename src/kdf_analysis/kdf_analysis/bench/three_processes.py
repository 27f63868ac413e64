"""The benchmarks of the graph as three processes (``kdf node sim|control|analysis``, the way a
rig runs it) and the soak: the figures the nodes log when they stop, the CPU time and the
memory of each process."""
import contextlib
import ctypes
import math
import os
import re
import resource
import signal
import subprocess
import sys
import time

import numpy as np

from kdf_analysis.bench.one_process import graph_env

# The figures of the nodes' last log lines: name: pattern of the number.
LOG_FIGURES = {
    'published': r'(\d+) samples published', 'controls': r'\((\d+) with the operating point\)',
    'answered': r'\((\d+) answering a sample\)',
    'median': r'latency median ([\d.]+) ms', 'p99': r'p99 ([\d.]+) ms',
    'pace': r'real-time factor ([\d.]+)',
    'analysed': r'(\d+) samples received', 'controlled': r'(\d+) engine_state received',
    'held': r'(\d+) held for the actuators',
    'on_topics': r'(\d+) on joint_states', 'blocks': r'(\d+) blocks,',
    'gaps': r'(\d+) lost between blocks',
    'first_wall': r'stepped over monotonic ([\d.]+) \.\.',
    'last_wall': r'monotonic [\d.]+ \.\. ([\d.]+) s',
}
# The executors a node process may spin (``kdf_sim.ros.spin`` takes the events executor).
EXECUTORS = {'events': None, 'single-threaded': 'SingleThreadedExecutor'}
NAMES = ('sim', 'control', 'analysis')
PR_SET_PDEATHSIG = 1  # prctl(2)
STOP_TIMEOUT = 1.5  # s a node process has to stop on SIGINT before it is killed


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
    runs = ((1000, 1.0, 0),) if quick else ((1000, 0.0, 0), (1000, 1.0, 0), (10000, 0.0, 0),
                                           (10000, 0.0, 1000), (10000, 1.0, 1000))
    for rate, pace, control_rate in runs:
        duration = seconds if rate == 1000 else max(1.0, seconds / 2.5)
        run = graph_processes(rate, pace, duration, control_rate=control_rate)
        control = f', operating point at {control_rate // 1000} kHz' if control_rate else ''
        label = (f'graph {rate // 1000} kHz{control} three processes '
                 f'{"paced 1x" if pace else "unpaced"}')
        rows += graph_rows(label, run, '0' if rate == 1000 and pace else '-',
                           '>= 1' if pace else '-')
    return rows


def soak(seconds, progress=None, out='kdf-soak', rate=1000, control_rate=0, parameters=None,
         label='graph 1 kHz three processes paced 1x'):
    """The three-process graph paced at 1x for ``seconds`` (at ``rate`` Hz, the operating point
    at ``control_rate``, further node ``parameters`` as graph_processes takes them, rows named
    by ``label``): the rows of bench_graph_processes and each process's resident memory growth
    from the first tenth of the run to its middle and from the middle to the end (a leak grows
    in both halves; a warm-up only in the first). Writes the resident memory over time to
    OUT.csv and OUT.png (``out`` None: no files)."""
    run = graph_processes(rate, 1.0, seconds, progress, control_rate, parameters)
    rows = graph_rows(f'soak {seconds:g} s, {label}', run, '0', '>= 1')
    samples = run['rss']
    if out is not None:
        from kdf_analysis.plots import memory_plot
        from kdf_sim.common.outputs import written
        with written(f'{out}.csv', 'w') as stream:
            stream.write('time_s,' + ','.join(f'{name}_rss_mb' for name in NAMES) + '\n')
            for t, rss in samples:
                stream.write(f'{t:.1f},' + ','.join(f'{rss[name]:.2f}' for name in NAMES)
                             + '\n')
        memory_plot(samples, NAMES, f'kdf bench --soak {seconds:g}: resident memory, {label}',
                    f'{out}.png')

    def at(fraction):
        return next((r for t, r in samples if t >= fraction * seconds),
                    samples[-1][1]) if samples else {}
    early, middle, late = at(0.1), at(0.5), samples[-1][1] if samples else {}
    for name in NAMES:
        first = middle.get(name, math.nan) - early.get(name, math.nan)
        rows.append({'name': f'soak: {name} resident memory, {0.5 * seconds:g} s -> the end',
                     'figure': late.get(name, math.nan) - middle.get(name, math.nan),
                     'unit': f'MB growth ({0.1 * seconds:g} s -> {0.5 * seconds:g} s: '
                             f'{first:+.1f}; {early.get(name, math.nan):.1f} -> '
                             f'{late.get(name, math.nan):.1f})',
                     'target': '~0'})
    return rows


def graph_rows(label, run, lost_target, pace_target):
    """The rows of one run of ``graph_processes``."""
    figures, lost, cpu, peak = run['figures'], run['lost'], run['cpu'], run['peak']
    share = run.get('share', {})
    pace = figures.get('pace', math.nan)
    need = {name: share.get(name, math.nan) / pace if pace else math.nan for name in NAMES}
    return [{'name': f'{label}: real-time factor', 'figure': figures.get('pace', math.nan),
             'unit': 'sim s / wall s', 'target': pace_target},
            {'name': f'{label}: messages lost (worst topic)', 'figure': max(lost.values()),
             'unit': f'of {figures["published"]:.0f} / {figures["controls"]:.0f} '
                     f'({lost["analysed"]:.0f} / {lost["controlled"]:.0f} / '
                     f'{lost["answered"]:.0f}; {figures.get("held", 0.0):.0f} held)',
             'target': lost_target},
            {'name': f'{label}: loop latency median / p99', 'figure': figures.get('p99', math.nan),
             'unit': f'ms p99 (median {figures.get("median", math.nan):.2f})', 'target': '-'},
            {'name': f'{label}: CPU s sim / control / analysis', 'figure': cpu['sim'],
             'unit': f's ({cpu["control"]:.1f} / {cpu["analysis"]:.1f})', 'target': '-'},
            {'name': f'{label}: peak memory sim / control / analysis', 'figure': peak['sim'],
             'unit': f'MB ({peak["control"]:.0f} / {peak["analysis"]:.0f})', 'target': '-'},
            {'name': f'{label}: CPU while stepping sim / control / analysis',
             'figure': 100 * share.get('sim', math.nan),
             'unit': f'% of a core ({100 * share.get("control", math.nan):.0f} / '
                     f'{100 * share.get("analysis", math.nan):.0f})', 'target': '-'},
            # What each process needs, whatever the pace it reached: 1x on 2 cores needs each
            # below 1 and their sum below 2 (less what else runs).
            {'name': f'{label}: CPU per second of sim time sim / control / analysis',
             'figure': need['sim'], 'unit': f'core s ({need["control"]:.2f} / '
                                            f'{need["analysis"]:.2f})', 'target': '-'}]


def graph_processes(rate, pace, duration, progress=None, control_rate=0, parameters=None,
                    executor='events'):
    """Runs ``kdf node control``, ``kdf node analysis`` and a ``kdf node sim`` of ``duration`` s
    at ``rate`` Hz (paced at ``pace``, 0 unpaced) that waits for the other two, with further
    ``parameters`` ({node: {name: value}}) and each spinning ``executor`` (EXECUTORS); returns
    the nodes' logged figures, losses per consumer, CPU s, peak and sampled resident memory
    (MB). Interrupted (Ctrl-C, SIGTERM, an error), it stops the three processes before it goes
    on."""
    env = graph_env()
    parameters = {name: dict((parameters or {}).get(name, {})) for name in NAMES}
    parameters['sim'] = {'publish_rate': float(rate), 'duration': duration,
                         'real_time_factor': pace, 'control_rate': float(control_rate),
                         'wait_subscribers': 1.0, **parameters['sim']}
    processes = {}
    try:
        for name in ('control', 'analysis', 'sim'):
            processes[name] = subprocess.Popen(
                node_command(name, parameters[name], executor), env=env, stderr=subprocess.PIPE,
                text=True, preexec_fn=_die_with_parent)
        blocks = parameters['analysis'].get('input') == 'sample_blocks'
        return _measure({name: processes[name] for name in NAMES}, duration, progress, blocks)
    except BaseException:
        stop_processes(processes.values())
        raise


def node_command(name, parameters, executor='events'):
    """The command of ``kdf node NAME`` with ROS ``parameters`` ({name: value}), spinning
    ``executor`` (one of EXECUTORS)."""
    ros = [f'{key}:={value}' for key, value in parameters.items()]
    args = ['node', name] + (['--ros-args'] + [a for r in ros for a in ('-p', r)] if ros else [])
    if EXECUTORS[executor] is None:
        return [sys.executable, '-m', 'kdf_analysis.app'] + args
    # The node's own main loop, only with another executor in it.
    script = ('import sys; import rclpy.executors; import kdf_sim.ros.spin as spin; '
              f'spin.EventsExecutor = rclpy.executors.{EXECUTORS[executor]}; '
              'from kdf_analysis.app.main import main; sys.exit(main(sys.argv[1:]))')
    return [sys.executable, '-c', script] + args


def _measure(processes, duration, progress, blocks=False):
    """The figures of ``graph_processes`` while its processes run, and after they stop."""
    sim = processes['sim']
    peak = {name: 0.0 for name in processes}
    rss, trace, begun = [], [], time.monotonic()
    started = _children_cpu()
    while sim.poll() is None:  # reaps the sim: its CPU is what the children's count grew by
        for name, process in processes.items():
            peak[name] = max(peak[name], _memory(process.pid, 'VmHWM'))
        now = time.monotonic()
        rss.append((now - begun, {name: _memory(p.pid, 'VmRSS') for name, p in processes.items()}))
        trace.append((now, {name: _cpu_seconds(p.pid) for name, p in processes.items()}))
        if progress:
            progress(min(now - begun, duration), duration)
        time.sleep(0.1 if duration < 60 else 5.0)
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
    figures = log_figures(logs.values())
    # The engine states a starting controller holds while it waits for the actuators' state
    # are not answered on purpose: not lost.
    # The analysis takes every sample in blocks, or those the sim put on joint_states.
    samples = figures.get('published' if blocks else 'on_topics', figures.get('published', 0.0))
    sent = {'analysed': samples, 'controlled': figures.get('controls', 0.0),
            'answered': figures.get('controls', 0.0) - figures.get('held', 0.0)}
    lost = {k: sent[k] - figures.get(k, 0.0) for k in sent}
    share = cpu_share(trace, figures.get('first_wall', math.nan),
                      figures.get('last_wall', math.nan))
    return {'figures': figures, 'lost': lost, 'cpu': cpu, 'peak': peak, 'rss': rss,
            'share': share}


def cpu_share(trace, start, end):
    """{process: the share of a core it used from wall time ``start`` to ``end``} (monotonic
    s) out of ``trace``, [(monotonic s, {process: CPU s})], interpolated; NaN where the span
    is not within the trace (processes still starting count nothing, the sim's end its own)."""
    names = trace[0][1] if trace else {}
    if not (trace and trace[0][0] <= start < end):
        return dict.fromkeys(names, math.nan)
    times = [t for t, _ in trace]

    def at(name, t):
        return float(np.interp(t, times, [c[name] for _, c in trace]))
    # The sim's last sample comes a moment after its end: its CPU to the last sample taken.
    end = min(end, times[-1])
    return {name: (at(name, end) - at(name, start)) / (end - start) for name in names}


def _cpu_seconds(pid):
    """CPU s (user and system) of a running process from /proc (Linux); 0 where unknown."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as stat:
            fields = stat.read().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return 0.0


def _die_with_parent():
    """In a node process before it starts (Linux): SIGTERM, on which a node stops cleanly,
    when the bench that started it dies without stopping it (SIGKILL)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)


def stop_processes(processes, timeout=STOP_TIMEOUT):
    """Stops the node processes: SIGINT (a node stops cleanly on it), SIGKILL for any still
    running after ``timeout`` s; each is reaped."""
    processes = list(processes)
    for process in processes:
        if process.poll() is None:
            with contextlib.suppress(OSError):
                process.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout
    for process in processes:
        try:
            process.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            with contextlib.suppress(OSError):
                process.kill()
            process.wait()
        for stream in (process.stdout, process.stderr):
            if stream is not None:
                with contextlib.suppress(OSError):
                    stream.close()


def log_figures(logs):
    """The figures of ``LOG_FIGURES`` found in the nodes' logs: {name: number}."""
    figures = {}
    for text in logs:
        for key, pattern in LOG_FIGURES.items():
            found = re.search(pattern, text)
            if found:
                figures[key] = float(found.group(1))
    return figures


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
    """CPU s (user and system) of the reaped child processes."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime
