"""``kdf estimate BAG``: rig parameters fitted to a rig recording (a ``kdf rig`` bag, or the
rig's signals named by path in any bag), from the start the parameter file gives or, with
--starts, from that and others spread over the parameters' bounds (the fits on processes or a
Dask cluster)."""
import contextlib
import time

from kdf_analysis.app.common import (
    add_project,
    add_scheduler_option,
    load_rig,
    on_scheduler,
    project_of,
    read_recording,
    rig_fields,
)
from kdf_analysis.bags.options import add_rig_options, rig_request
from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import integer


def add_parser(commands):
    parser = commands.add_parser(
        'estimate', help='fit rig parameters to a rig recording',
        description='Fits chosen rig parameters within physical bounds to a recording (a bag '
                    'with /rig/measurements) on the torque trace at the start speed and the 1.5th '
                    'and 3rd order over the ramp; prints the estimates with 95 % intervals and '
                    'the correlation of model and measurement, and writes the fitted parameter '
                    'file. A parameter the recording does not determine is flagged (no interval, '
                    '"identifiable": false). With --signal the recording is read by path from '
                    'any bag: the torque, the carrier angle (--angle, --angle-from-speed or '
                    '--angle-from-pulses), the set-point (--setpoint) and optionally the speed, '
                    'eccentricity and phase.')
    parser.add_argument('bag', metavar='BAG', help='the bag folder (or file)')
    parser.add_argument('--fit', nargs='+',
                        default=['coupling_stiffness', 'coupling_damping', 'carrier_friction'],
                        help='parameters to fit, each once (default coupling_stiffness '
                             'coupling_damping carrier_friction)')
    parser.add_argument('--params', metavar='FILE.yaml',
                        help='the model to start from (default built-in)')
    add_project(parser, 'its rig section and KDF mechanism, under --params')
    parser.add_argument('--out', default='kdf-rig-fitted.yaml',
                        help='fitted parameter file (default kdf-rig-fitted.yaml)')
    parser.add_argument('--max-evaluations', type=int, default=60,
                        help='model runs at most, those of the Jacobians included (default 60; '
                             'from the number of parameters + 1 to 10000)')
    parser.add_argument('--starts', type=int, default=1,
                        help='fits from this many starts, the best kept: the --params values '
                             'and others of the --fit parameters spread over their bounds (1 '
                             'to 1000; default 1)')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the spread of --starts (0 to 4294967295; default 0)')
    parser.add_argument('--workers', type=int, default=2,
                        help='processes for the fits of --starts (1 to 64; default 2)')
    add_scheduler_option(parser)  # the fits of --starts as tasks of a Dask cluster
    parser.add_argument('--json', action='store_true', help='print the report as one JSON object')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    add_rig_options(parser)
    return parser


def read_rig(args, label, rig):
    """The recording of ``args.bag``: a kdf rig bag's /rig/measurements, or with --signal the
    signals the options name by path (the eccentricity and phase, where not named, those of
    ``rig``)."""
    from kdf_analysis.rig import fit as rig_fit
    from kdf_analysis.rig.recording import read_rig_signals
    request = rig_request(args)
    if request is None:
        return read_recording(args, label)
    reading = Progress(f'{label}: reading', 1, 'messages', enabled=not args.no_progress)
    data = read_rig_signals(args.bag, request, rig.eccentricity, rig.phase, reading.update)
    reading.close()
    return rig_fit.recording(data)


def rig_text(rig, comment=''):
    """A parameter file's text: the rig's numeric parameters in a ``rig:`` section,
    ``comment`` as its header."""
    import yaml
    header = ''.join(f'# {line}\n' for line in comment.splitlines())
    values = {name: float(getattr(rig, name)) for name in rig_fields()}
    return header + yaml.safe_dump({'rig': values}, sort_keys=False)


def write_rig(rig, path, comment=''):
    """Writes the parameter file of ``rig`` whole or not at all."""
    from kdf_sim.common.outputs import write_file
    text = rig_text(rig, comment)
    write_file(path, lambda stream: stream.write(text))


def interval(value, digits):
    """The 95 % interval of a fitted parameter as text, or why there is none."""
    if not value['identifiable']:
        return f'not determined: {value["why"]}'
    low, high = value['ci95']
    return f'95 % [{low:.{digits}g}, {high:.{digits}g}]'


def main(args, ros):
    from kdf_analysis.rig import fit as rig_fit
    from kdf_analysis.rig.starts import spread_starts
    from kdf_sim.common.outputs import dumps, output_file
    names = list(args.fit)
    budget = rig_fit.check_fit(names, args.max_evaluations)
    workers = integer('--workers', args.workers, 1, 64)
    rig_request(args)  # the signal options checked before the work
    output_file(args.out, '--out')
    start = load_rig(args.params, project_of(args))
    starts = spread_starts(start, names, args.starts, args.seed)
    # One start fits here, as before --starts; several go through run_jobs, to a cluster too
    # (whose address is checked, and answers, before the recording is read).
    with on_scheduler(args) if len(starts) > 1 else contextlib.nullcontext():
        rec = read_rig(args, 'kdf estimate', start)
        started = time.monotonic()
        fitted, report = fit_starts(args, rec, starts, names, budget, workers)
    report.update({'bag': str(args.bag), 'parameter_file': str(args.out),
                   'wall_time_s': time.monotonic() - started})
    estimates = '\n'.join(f'{n}: {v["estimate"]:.6g} ({interval(v, 4)})'
                          for n, v in report['fitted'].items())
    best = (f'\nbest of {len(starts)} starts: start {report["best_start"]}'
            if len(starts) > 1 else '')
    write_rig(fitted, args.out, f'kdf estimate {args.bag}: fitted {", ".join(names)}{best}\n'
                                + estimates)
    if args.json:
        print(dumps(report))
        return 0
    if len(starts) > 1:
        print_starts(report)
    for name, value in report['fitted'].items():
        print(f"{name:20} {value['estimate']:12.6g}  {interval(value, 5)}  "
              f"(start {value['start']:.5g})")
    print('correlation ' + ', '.join(f'{k} {v:.4f}' for k, v in report['correlation'].items()))
    print(f"cost {report['cost_start']:.4g} -> {report['cost_final']:.4g} in "
          f"{report['evaluations']} model runs, {report['wall_time_s']:.1f} s; "
          f"parameters {args.out}")
    if not report['identifiable']:
        unknown = [n for n, v in report['fitted'].items() if not v['identifiable']]
        print(f'not identifiable from this recording: {", ".join(unknown)} (the file holds '
              'the values the fit ended at; fit without them, or record more)')
    return 0


def fit_starts(args, rec, starts, names, budget, workers):
    """(fitted, report) of the fit from the one of ``starts``, here, its progress in model
    runs (as before --starts); of several, the best of their fits on ``workers`` processes
    (or the cluster in use), their progress in fits, the report listing every start. Each
    fit of ``budget`` model runs."""
    from kdf_analysis.rig import fit as rig_fit
    from kdf_analysis.rig.starts import estimate_starts
    one = len(starts) == 1
    bar = Progress('kdf estimate', budget if one else len(starts), 'model runs' if one else 'fits',
                   enabled=not args.no_progress)
    try:
        if one:
            return rig_fit.estimate(rec, starts[0], names, budget, bar.update)
        return estimate_starts(rec, starts, names, budget, workers, bar.update)
    finally:
        bar.close()


def print_starts(report):
    """One line per start of a multi-start fit: its values and those its fit ended at, the
    final cost, the model runs and the status (or why it failed); then which was best."""
    for i, one in enumerate(report['starts']):
        if 'error' in one:
            values = ', '.join(f'{n} {v:.5g}' for n, v in one['start'].items())
            print(f"start {i}: {values}; no fit: {one['error']}")
            continue
        values = ', '.join(f'{n} {v:.5g} -> {one["fitted"][n]:.5g}'
                           for n, v in one['start'].items())
        print(f"start {i}: {values}; cost {one['cost_final']:.4g} in {one['evaluations']} "
              f"model runs: {one['status']}")
    print(f"best: start {report['best_start']} of {len(report['starts'])}")
