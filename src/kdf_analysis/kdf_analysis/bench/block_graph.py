"""The benchmarks of the graph at a rig's sample rate (10 kHz and more) as three processes: the
samples in blocks (``sample_blocks``) beside the per-sample topics at a lower rate, against
the per-sample graph (every sample a JointState, the analysis on them) in the same run; the
choices (block size, the per-sample rate, the executor); the highest sample rate that holds
real time paced; and the soak.

Every row names its configuration in full (sample rate, operating point, block rate,
joint_states rate, what the analysis reads, executor, pace) and the machine's load average
over the benchmark comes as a row of its own: the figures of a loaded machine are low, and a
re-run on a quiet one compares row by row."""
import math
import os

from kdf_analysis.bench.three_processes import graph_processes, graph_rows, soak

RATE = 10_000  # Hz: the sample rate of the targets
CONTROL = 1000  # Hz: the operating point and the commands
BLOCKS = {'sim': {'block_rate': 100.0, 'joint_states_rate': 1000.0},
          'analysis': {'input': 'sample_blocks'}}
PER_SAMPLE = {'sim': {'block_rate': 0.0, 'joint_states_rate': 0.0},
              'analysis': {'input': 'joint_states'}}
RATES = (10_000, 20_000, 25_000, 40_000, 50_000, 100_000)  # tried for the highest 1x rate
HOLDS = 0.99  # a paced run holds real time at this factor or more, with nothing lost


def configured(sim=None, analysis=None, base=BLOCKS):
    """Node parameters of ``base`` with the sim's and the analysis node's changed."""
    return {'sim': {**base['sim'], **(sim or {})},
            'analysis': {**base['analysis'], **(analysis or {})}}


def describe(rate, pace, parameters, executor='events'):
    """The configuration of a run in words, for its rows' names (``rate`` None: the rate
    tried)."""
    sim, analysis = parameters['sim'], parameters['analysis']
    size = f' ({rate / sim["block_rate"]:.0f} samples)' if rate and sim['block_rate'] else ''
    blocks = f'blocks {sim["block_rate"]:g} Hz{size}' if sim['block_rate'] else 'no blocks'
    joints = sim['joint_states_rate'] or rate
    return (f'{f"{rate / 1000:g} kHz" if rate else "rate tried"}, op {CONTROL / 1000:g} kHz, '
            f'{blocks}, joint_states {f"{joints / 1000:g} kHz" if joints else "every sample"}, '
            f'analysis on {analysis["input"]}, {executor} executor, 3 processes '
            f'{"paced 1x" if pace else "unpaced"}')


def run_rows(rate, pace, duration, parameters, executor='events', targets=True):
    """The rows of one three-process run (``graph_rows``), the targets of issue 17 on the
    real-time factor, losses and latency where ``targets``."""
    run = graph_processes(rate, pace, duration, control_rate=CONTROL, parameters=parameters,
                          executor=executor)
    pace_target = ('>= 1' if pace else '>= 3') if targets else '-'
    rows = graph_rows(describe(rate, pace, parameters, executor), run,
                      '0' if targets and pace else '-', pace_target)
    if targets and pace:
        rows[2]['target'] = '< 2'
    return rows


def load_row(before):
    """The machine's load average over a benchmark (from ``before``, os.getloadavg() at its
    start): other work on the machine makes every figure low."""
    after = os.getloadavg()
    return {'name': 'machine load average over the block benchmarks (1 min, start / end)',
            'figure': 0.5 * (before[0] + after[0]),
            'unit': f'runnable ({before[0]:.1f} / {after[0]:.1f}; {os.cpu_count()} cores)',
            'target': f'< {os.cpu_count()}'}


def bench_block_graph(quick):
    """10 kHz sampled, operating point and commands at 1 kHz, three processes: the samples in
    blocks of 100 Hz beside joint_states at 1 kHz with the analysis on the blocks, paced and
    unpaced, against the per-sample graph of the same rates (every sample a JointState, the
    analysis on them); unpaced, the choices: block rate 10 / 1000 Hz, joint_states at 10 kHz
    and at 100 Hz, the single-threaded executor."""
    before = os.getloadavg()
    seconds = 2.0 if quick else 4.0
    rows = []
    for pace in ((1.0,) if quick else (1.0, 0.0)):
        rows += run_rows(RATE, pace, seconds, BLOCKS)
        rows += run_rows(RATE, pace, seconds, PER_SAMPLE, targets=False)
    if not quick:
        for sim in ({'block_rate': 10.0}, {'block_rate': 1000.0}, {'joint_states_rate': 0.0},
                    {'joint_states_rate': 100.0}):
            rows += run_rows(RATE, 0.0, seconds, configured(sim), targets=False)
        rows += run_rows(RATE, 0.0, seconds, BLOCKS, 'single-threaded', targets=False)
    _baseline(rows)
    return rows + [load_row(before)]


def _baseline(rows):
    """The per-sample graph's figures as the baseline of the blocks' rows of the same pace."""
    figures = {row['name']: row for row in rows}
    for row in rows:
        if 'analysis on sample_blocks' in row['name'] and 'events' in row['name']:
            name = row['name'].replace(', blocks 100 Hz (100 samples)', ', no blocks').replace(
                'joint_states 1 kHz, analysis on sample_blocks',
                'joint_states 10 kHz, analysis on joint_states')
            baseline = figures.get(name)
            if baseline is not None and math.isfinite(baseline['figure']) and baseline['figure']:
                row['baseline'] = baseline['figure']
                row['ratio'] = row['figure'] / baseline['figure']


def bench_block_rate_limit(quick):
    """The highest sample rate (of RATES) the block graph holds paced at 1x (real-time factor
    at least HOLDS, no sample or command lost): each rate from 10 kHz up until one fails
    (``quick``: 10 and 20 kHz)."""
    before = os.getloadavg()
    held, rows = 0, []
    for rate in RATES[:2] if quick else RATES:
        run = run_rows(rate, 1.0, 2.0, BLOCKS, targets=False)
        rows += run[:3]
        if not (run[0]['figure'] >= HOLDS and run[1]['figure'] == 0):
            break
        held = rate
    rows.append({'name': f'highest sample rate holding 1x paced ({describe(None, 1.0, BLOCKS)})',
                 'figure': held / 1000,
                 'unit': f'kHz (of {", ".join(f"{r // 1000}" for r in RATES)})',
                 'target': '>= 10'})
    return rows + [load_row(before)]


def bench_block_soak(quick, seconds=None, progress=None, out=None):
    """The block graph at 10 kHz paced at 1x for ``seconds`` (default 60, ``quick`` 10; the
    ten-minute soak is 600): the rows of the run and each process's memory growth (soak);
    ``out``: the memory over time into OUT.csv and OUT.png."""
    before = os.getloadavg()
    seconds = seconds or (10.0 if quick else 60.0)
    rows = soak(float(seconds), progress, out, RATE, CONTROL, BLOCKS,
                describe(RATE, 1.0, BLOCKS))
    return rows + [load_row(before)]
