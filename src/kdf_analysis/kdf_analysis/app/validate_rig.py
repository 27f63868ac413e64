"""``kdf validate-rig BAG``: the paper's Fig. 9 for a rig recording (a ``kdf rig`` bag, or the
rig's signals named by path in any bag), model against measurement."""
import contextlib
from pathlib import Path

from kdf_analysis.app.common import add_project, load_rig, project_of
from kdf_analysis.app.estimate import read_rig
from kdf_analysis.bags.options import add_rig_options, rig_request
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError, in_range


def add_parser(commands):
    parser = commands.add_parser(
        'validate-rig', help='the paper\'s Fig. 9 for a rig recording: model against measurement',
        description='(a) the torque over time at the start speed, (b) the 1.5th and 3rd order '
                    'over speed, model against measurement, with the first eigenfrequency marked: '
                    'fig9.png and fig9.json in --out. With --signal the recording is read by path '
                    'from any bag, as kdf estimate reads it.')
    parser.add_argument('bag', metavar='BAG', help='the bag folder (or file)')
    parser.add_argument('--params', metavar='FILE.yaml',
                        help='rig parameters (default built-in)')
    add_project(parser, 'its rig section and KDF mechanism, under --params')
    parser.add_argument('--trace-length', type=float, default=0.3,
                        help='s of torque trace in (a) (default 0.3)')
    parser.add_argument('--out', default='kdf-validate-rig',
                        help='folder for the files (default kdf-validate-rig)')
    parser.add_argument('--json', action='store_true', help='print the result as one JSON object')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    add_rig_options(parser)
    return parser


def main(args, ros):
    from kdf_analysis.plots import rig_validation_plot
    from kdf_sim.common.outputs import dumps, output_file, output_folder, write_file
    from kdf_sim.rig.model import Diverged
    trace_length = in_range('--trace-length', args.trace_length, 0.01, 100.0, 's')
    rig_request(args)  # the signal options checked before the work
    rig = load_rig(args.params, project_of(args))
    new = not Path(args.out).exists()
    out = output_folder(args.out, '--out')
    try:
        for name in ('fig9.json', 'fig9.png'):
            output_file(out / name, '--out')
        rec = read_rig(args, 'kdf validate-rig', rig)
        try:
            result = comparison(rec, rig, trace_length)
        except Diverged as error:
            raise InputError('--params', f'the rig model diverges with these parameters at '
                                         f't = {error.time:.4g} s (step {error.step:.3g} s)'
                             ) from None
        result = {'bag': str(args.bag), 'parameters': args.params or 'built-in', **result}
        text = dumps(result)
        write_file(out / 'fig9.json', lambda stream: stream.write(text))
        rig_validation_plot(result, out / 'fig9.png')
    except BaseException:
        if new:  # the folder made for this run, left empty: nothing of it stays
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    result['files'] = [str(out / 'fig9.json'), str(out / 'fig9.png')]
    if args.json:
        print(dumps(result))
    else:
        trace = result['trace']
        print(f"(a) torque at {trace['speed_rpm']:.0f} rpm, "
              f"e = {1e3 * trace['eccentricity']:.1f} mm: correlation {trace['correlation']:.4f}")
        for cut in result['orders']:
            print(f"(b) order {cut['order']:g} over {min(cut['speed_rpm']):.0f}-"
                  f"{max(cut['speed_rpm']):.0f} rpm: correlation {cut['correlation']:.4f}")
        print(f"first eigenfrequency {result['eigenfrequency_hz']:.1f} Hz: order 3 at "
              f"{result['resonance_speed_rpm']['3']:.0f} rpm")
        print('files ' + ' '.join(result['files']))
    return 0


def comparison(rec, rig, trace_length):
    """Fig. 9's figures of the recording ``rec`` against the model ``rig``: (a) the torque
    over ``trace_length`` s from the start of the compared part, (b) the orders over speed, the
    first eigenfrequency (Hz) and the speeds (rpm) at which the orders meet it."""
    import numpy as np

    from kdf_analysis.rig import fit as rig_fit
    from kdf_sim.rig.model import rig_modes
    compared = rig_fit.Comparison(rec)
    signals = rig_fit.simulate(rec, rig)
    d = rec.data
    start = int(np.argmax(compared.mask))
    window = slice(start, min(start + int(round(trace_length * rec.sample_rate)), d['time'].size))
    model_trace = np.interp(d['carrier_angle'][window], signals['carrier_angle'],
                            signals['torque_sensor'])
    _, model_cuts = compared.model_features(signals)
    modes = rig_modes(rig.with_values(eccentricity=rec.eccentricity, phase=rec.phase),
                      float(np.median(d['carrier_speed'])) / RPM)
    first = modes.coupling_hz
    measured = d['torque_sensor_torque'][window]
    return {
        'trace': {'speed_rpm': float(np.mean(d['carrier_speed'][window]) / RPM),
                  'eccentricity': rec.eccentricity, 'time_s': d['time'][window].tolist(),
                  'measured': measured.tolist(), 'simulated': model_trace.tolist(),
                  'correlation': rig_fit.correlation(measured, model_trace)},
        'orders': [{'order': k, 'speed_rpm': compared.speed.tolist(),
                    'measured': compared.amplitudes[:, j].tolist(),
                    'simulated': model_cuts[:, j].tolist(),
                    'correlation': rig_fit.correlation(compared.amplitudes[:, j],
                                                       model_cuts[:, j])}
                   for j, k in enumerate(rig_fit.CUT_ORDERS)],
        'eigenfrequency_hz': first,
        'resonance_speed_rpm': {f'{k:g}': 60.0 * first / k for k in rig_fit.CUT_ORDERS},
    }
