"""``kdf estimate BAG``: rig parameters fitted to a rig recording."""
import json
import time
from pathlib import Path

from kdf_analysis.app.common import load_rig, read_recording, rig_fields
from kdf_sim.common.progress import Progress


def add_parser(commands):
    parser = commands.add_parser(
        'estimate', help='fit rig parameters to a rig recording',
        description='Fits chosen rig parameters within physical bounds to a recording (a bag '
                    'with /rig/measurements) on the torque trace at the start speed and the 1.5th '
                    'and 3rd order over the ramp; prints the estimates with 95 % intervals and '
                    'the correlation of model and measurement, and writes the fitted parameter '
                    'file.')
    parser.add_argument('bag', metavar='BAG', help='the bag folder (or file)')
    parser.add_argument('--fit', nargs='+',
                        default=['coupling_stiffness', 'coupling_damping', 'carrier_friction'],
                        help='parameters to fit (default coupling_stiffness coupling_damping '
                             'carrier_friction)')
    parser.add_argument('--params', metavar='FILE.yaml',
                        help='the model to start from (default built-in)')
    parser.add_argument('--out', default='kdf-rig-fitted.yaml',
                        help='fitted parameter file (default kdf-rig-fitted.yaml)')
    parser.add_argument('--max-evaluations', type=int, default=60,
                        help='model runs at most (default 60)')
    parser.add_argument('--json', action='store_true', help='print the report as one JSON object')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    return parser


def write_rig(rig, path, comment=''):
    """A parameter file with the rig's numeric parameters in a ``rig:`` section, ``comment``
    as its header."""
    import yaml
    header = ''.join(f'# {line}\n' for line in comment.splitlines())
    values = {name: float(getattr(rig, name)) for name in rig_fields()}
    Path(path).write_text(header + yaml.safe_dump({'rig': values}, sort_keys=False))


def main(args, ros):
    from kdf_analysis.rig import fit as rig_fit
    start = load_rig(args.params)
    rec = read_recording(args, 'kdf estimate')
    bar = Progress('kdf estimate', args.max_evaluations, 'model runs',
                   enabled=not args.no_progress)
    started = time.monotonic()
    fitted, report = rig_fit.estimate(rec, start, list(args.fit), args.max_evaluations,
                                      bar.update)
    bar.close()
    report.update({'bag': str(args.bag), 'parameter_file': str(args.out),
                   'wall_time_s': time.monotonic() - started})
    estimates = '\n'.join(f'{n}: {v["estimate"]:.6g} '
                          f'(95 % {v["ci95"][0]:.4g} .. {v["ci95"][1]:.4g})'
                          for n, v in report['fitted'].items())
    write_rig(fitted, args.out, f'kdf estimate {args.bag}: fitted {", ".join(args.fit)}\n'
                                + estimates)
    if args.json:
        print(json.dumps(report))
    else:
        for name, value in report['fitted'].items():
            print(f"{name:20} {value['estimate']:12.6g}  95 % [{value['ci95'][0]:.5g}, "
                  f"{value['ci95'][1]:.5g}]  (start {value['start']:.5g})")
        print('correlation ' + ', '.join(f'{k} {v:.4f}' for k, v in report['correlation'].items()))
        print(f"cost {report['cost_start']:.4g} -> {report['cost_final']:.4g} in "
              f"{report['evaluations']} model runs, {report['wall_time_s']:.1f} s; "
              f"parameters {args.out}")
    return 0
