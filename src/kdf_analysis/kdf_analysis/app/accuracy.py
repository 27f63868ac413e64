"""``kdf accuracy``: the accuracy of the order tracking on synthetic records with known truth."""
from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import InputError, in_range

MAX_SEED = 2 ** 64 - 1
SHAPES = ('rectangular', 'hann', 'flattop')


def add_parser(commands):
    parser = commands.add_parser(
        'accuracy', help='accuracy of the order tracking on synthetic records with known truth',
        description='Runs the accuracy cases of the order analysis (noise, run-ups, an amplitude '
                    'step, close orders, encoder errors, a resonance) and prints per case and '
                    'order the amplitude and phase error against the bound (tracked windows: '
                    'the Cramer-Rao bound of the window; Vold-Kalman: the scatter its bandwidth '
                    'predicts) plus the bias budget, and the latency of a step.')
    parser.add_argument('--seed', type=int, default=1,
                        help=f'seed of the noise, 0 to {MAX_SEED} (default 1)')
    parser.add_argument('--method', choices=('tracked', 'vold-kalman', 'all'), default='tracked',
                        help='tracked: angle-domain windows (--window); vold-kalman: the '
                             'Vold-Kalman order filter (--bandwidth); all: both, every window '
                             '(default tracked)')
    parser.add_argument('--window', choices=(*SHAPES, 'all'), default='rectangular',
                        help='window shape of the tracker (over 2, 4 and 10 revolutions: '
                             'half orders resolved), or all of them one after another '
                             '(default rectangular)')
    parser.add_argument('--bandwidth', type=float, default=2.0,
                        help='vold-kalman: -3 dB bandwidth of the envelopes (Hz, 0.5 to 50; '
                             'default 2)')
    parser.add_argument('--json', action='store_true',
                        help='print the results as one JSON object')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    return parser


def main(args, ros):
    from kdf_analysis.orders import accuracy, accuracy_vk
    from kdf_sim.common.outputs import dumps
    if not 0 <= args.seed <= MAX_SEED:
        raise InputError('--seed', f'must be a whole number in [0, {MAX_SEED}], got '
                                   f'{str(args.seed)[:30]}')
    bandwidth = in_range('--bandwidth', args.bandwidth, 0.5, 50.0, 'Hz')
    shapes = []
    if args.method == 'all' or (args.method == 'tracked' and args.window == 'all'):
        shapes = list(SHAPES)
    elif args.method == 'tracked':
        shapes = [args.window]
    runs = [(shape, lambda p, s=shape: accuracy.run(args.seed, p, s)) for shape in shapes]
    if args.method in ('vold-kalman', 'all'):
        runs.append(('vold-kalman', lambda p: accuracy_vk.run_vold_kalman(args.seed, p,
                                                                          bandwidth)))
    bar = Progress('kdf accuracy', len(accuracy.CASES) * len(runs), 'cases',
                   enabled=not args.no_progress)
    results = {}
    for i, (name, run) in enumerate(runs):
        results[name] = run(lambda done, total, i=i: bar.update(i * total + done))
    bar.close()
    if args.json:
        print(dumps(as_json(args, results, bandwidth, accuracy.SIGMAS)))
    else:
        print('\n\n'.join(f'{heading(name, bandwidth)}\n{accuracy.format_results(r)}'
                           for name, r in results.items()))
    return 0


def heading(name, bandwidth):
    """The title of one method's table."""
    if name == 'vold-kalman':
        return (f'method: vold-kalman, bandwidth {bandwidth:g} Hz (windows: the samples judged; '
                'sigma: the scatter the bandwidth predicts)')
    return f'window: {name}'


def as_json(args, results, bandwidth, sigmas):
    """One object: the tracked results by window (one window: its cases) and the
    Vold-Kalman ones."""
    out = {'sigmas': sigmas}
    windows = {name: cases for name, cases in results.items() if name != 'vold-kalman'}
    if args.method == 'all' or (args.method == 'tracked' and args.window == 'all'):
        out['windows'] = windows
    elif windows:
        out.update(window=args.window, cases=windows[args.window])
    if 'vold-kalman' in results:
        out['vold_kalman'] = {'bandwidth_hz': bandwidth, 'cases': results['vold-kalman']}
    return out
