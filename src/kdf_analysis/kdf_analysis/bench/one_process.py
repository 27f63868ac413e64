"""The benchmark of the graph in one process (sim, controller and analysis on one executor,
each run in a process of its own so that rclpy is initialised once per run)."""
import json
import os
import subprocess
import sys


def graph_env():
    """The environment of a benchmark's graph: this machine only, on the ROS domain
    ``KDF_BENCH_DOMAIN`` (default 97)."""
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                ROS_DOMAIN_ID=os.environ.get('KDF_BENCH_DOMAIN', '97'))


def bench_graph(quick):
    """The graph in one process (sim, controller, analysis, the main job's monitor of order
    tracks and diagnostics) at 1 kHz of sim time on a steady 2000 rpm: unpaced (the real-time
    factor it reaches) and paced at real time; messages lost on the topics the nodes consume
    (joint_states by the analysis, engine_state by the controller, actuator_command by the
    sim), and the loop latency from a sample leaving the sim to the command answering it
    arriving there (wall time, after the first 0.5 s); the real-time factor from the sim's
    first sample to its last."""
    rows = []
    seconds = 2.0 if quick else 5.0
    # (sample rate, pace, control_rate): 1 kHz both ways; 10 kHz unpaced with the operating
    # point at 1 kHz (every topic at 10 kHz: the three-process rows).
    runs = ((1000, 0.0, 0), (1000, 1.0, 0)) + (() if quick else ((10000, 0.0, 1000),))
    for rate, pace, control_rate in runs:
        duration = seconds if rate == 1000 else 1.0
        # A process of its own: rclpy is initialised once per run.
        script = ('import json; from kdf_analysis.bench.one_process import graph_run; '
                  f'print(json.dumps(graph_run({duration}, {pace}, {rate}, {control_rate})))')
        out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                             check=True, env=graph_env())
        summary = json.loads(out.stdout.strip().splitlines()[-1])
        operating_point = (f', operating point at {control_rate // 1000} kHz' if control_rate
                           else '')
        label = (f'graph {rate // 1000} kHz{operating_point} one process '
                 f'{"paced 1x" if pace else "unpaced"}')
        rows += summary_rows(label, summary, rate, pace)
    return rows


def summary_rows(label, summary, rate, pace):
    """The rows of one run: real-time factor, messages lost on the worst consumed topic, loop
    latency median and p99."""
    sent = {'joint_states': summary['messages']['drivetrain_torques'],
            'engine_state': summary['messages']['/clock'],
            'actuator_command': summary['messages']['/clock']}
    lost = max(sent[t] - summary['messages'][t] for t in sent)
    latency = summary['latency_s']
    target = '< 5' if pace and rate == 1000 else '-'
    return [{'name': f'{label}: real-time factor',
             'figure': summary['stepping_real_time_factor'], 'unit': 'sim s / wall s',
             'target': '>= 1' if pace else '-'},
            {'name': f'{label}: messages lost (worst topic)', 'figure': lost,
             'unit': f'of {sent["joint_states"]} / {sent["engine_state"]}',
             'target': '0' if rate == 1000 else '-'},
            {'name': f'{label}: loop latency median', 'figure': latency['median'] * 1e3,
             'unit': 'ms', 'target': target},
            {'name': f'{label}: loop latency p99', 'figure': latency['p99'] * 1e3, 'unit': 'ms',
             'target': target}]


def graph_run(seconds, pace, rate=1000, control_rate=0):
    """One run of the in-process graph (controller in its default mode, off: it answers every
    sample all the same) for ``bench_graph``."""
    from kdf_analysis.graph import inprocess as graph
    defaults = {'profile.time': [0.0], 'profile.speed_rpm': [2000.0], 'profile.load': [1.0],
                'duration': seconds, 'real_time_factor': pace, 'publish_rate': float(rate),
                'control_rate': float(control_rate)}
    _, summary = graph.run(['kdf-bench'], defaults, progress=False)
    return {k: summary[k] for k in ('stepping_real_time_factor', 'messages', 'latency_s')}
