"""``kdf accuracy``: the accuracy of the order tracking on synthetic records with known truth."""
from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import InputError

MAX_SEED = 2 ** 64 - 1


def add_parser(commands):
    parser = commands.add_parser(
        'accuracy', help='accuracy of the order tracking on synthetic records with known truth',
        description='Runs the accuracy cases of the order tracker (noise, run-ups, an amplitude '
                    'step, close orders, encoder errors, a resonance) and prints per case and '
                    'order the amplitude and phase error against the Cramer-Rao bound of the '
                    'window and the latency of a step.')
    parser.add_argument('--seed', type=int, default=1,
                        help=f'seed of the noise, 0 to {MAX_SEED} (default 1)')
    parser.add_argument('--json', action='store_true',
                        help='print the results as one JSON object')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    return parser


def main(args, ros):
    from kdf_analysis.orders import accuracy
    from kdf_sim.common.outputs import dumps
    if not 0 <= args.seed <= MAX_SEED:
        raise InputError('--seed', f'must be a whole number in [0, {MAX_SEED}], got '
                                   f'{str(args.seed)[:30]}')
    bar = Progress('kdf accuracy', len(accuracy.CASES), 'cases', enabled=not args.no_progress)
    results = accuracy.run(args.seed, bar.update)
    bar.close()
    if args.json:
        print(dumps({'sigmas': accuracy.SIGMAS, 'cases': results}))
    else:
        print(accuracy.format_results(results))
    return 0
