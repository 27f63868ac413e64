"""``kdf recover BAG``: a complete bag from an MCAP recording that was never closed."""
from kdf_sim.common.progress import Progress


def add_parser(commands):
    parser = commands.add_parser(
        'recover', help='a complete bag from an MCAP recording that was never closed (SIGKILL)',
        description='Reads the complete chunks of an MCAP recording without index or metadata '
                    '(its recorder was killed) and writes them into a new, complete bag; the '
                    'chunk being written when it stopped is lost.')
    parser.add_argument('bag', metavar='BAG', help='the bag folder (or .mcap file)')
    parser.add_argument('--out', required=True,
                        help='the new bag folder (must not exist; written whole or not at all)')
    parser.add_argument('--json', action='store_true', help='print the result as one JSON object')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    return parser


def main(args, ros):
    from kdf_analysis.bags.recover import recover
    from kdf_sim.common.outputs import dumps
    bar = Progress('kdf recover', 1, 'bytes', enabled=not args.no_progress)
    counts = recover(args.bag, args.out, bar.update)
    bar.close()
    result = {'bag': str(args.bag), 'out': str(args.out), 'messages': counts}
    if args.json:
        print(dumps(result))
    else:
        print(f"{sum(counts.values())} messages recovered into {args.out}: "
              + ', '.join(f'{topic} {n}' for topic, n in counts.items()))
    return 0
