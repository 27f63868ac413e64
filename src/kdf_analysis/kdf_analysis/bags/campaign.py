"""A test campaign of bags for ``kdf orders`` (pure; no rclpy): the bags a folder or a glob
names, a folder of outputs for each, and one summary of them all (JSON and CSV, each
written whole), where a bag that could not be tracked is a row saying why."""
import argparse
import contextlib
import csv
import functools
import glob
import math
from collections.abc import Callable
from pathlib import Path

from kdf_sim.common.batch import run_jobs
from kdf_sim.common.outputs import ResourceError, dumps, output_folder, write_file
from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import InputError, shown

SUMMARY = ('campaign.json', 'campaign.csv')
COLUMNS = ('bag', 'status', 'error', 'out', 'samples', 'windows', 'speed_min_rpm',
           'speed_max_rpm', 'order', 'amplitude_max', 'speed_at_max_rpm', 'amplitude_median')
GLOB = set('*?[')


def expand(arguments: list[str]) -> tuple[list[str], bool]:
    """(bags, whether they are a campaign) of the BAG arguments: one bag as it is; several
    bags, a glob (``'runs/*.mcap'``, its matches in order) or a folder that is no bag but
    holds bag folders (those, in order) are a campaign. InputError for a glob that matches
    nothing."""
    if len(arguments) == 1 and not GLOB & set(arguments[0]):
        folder = Path(arguments[0])
        try:
            inside = sorted(p for p in folder.iterdir() if (p / 'metadata.yaml').is_file()) \
                if folder.is_dir() and not (folder / 'metadata.yaml').exists() else []
        except OSError:  # not readable: the reader says so
            inside = []
        return ([str(p) for p in inside], True) if inside else (list(arguments), False)
    bags = []
    for argument in arguments:
        if GLOB & set(argument) and not Path(argument).exists():
            matches = sorted(glob.glob(argument))
            if not matches:
                raise InputError('BAG', f'no bag matches {shown(argument, 200, quote=False)}')
            bags.extend(matches)
        else:
            bags.append(argument)
    return bags, True


def folder_names(bags: list[str]) -> list[str]:
    """A folder name for each bag's outputs: its name (a file's without its suffix), made
    unique by a number where two bags share one."""
    names, taken = [], set()
    for bag in bags:
        path = Path(bag)
        base = (path.stem if path.suffix in ('.mcap', '.db3') else path.name) or 'bag'
        name, n = base, 1
        while name in taken:
            n += 1
            name = f'{base}_{n}'
        taken.add(name)
        names.append(name)
    return names


def summary_row(bag: str, out: str, result: dict) -> dict:
    """The summary of one tracked bag: its record and, per order of ``--orders``, the
    largest amplitude, the speed where it is, and the median amplitude."""
    orders = []
    for cut in result['orders']:
        pairs = [(a, s) for a, s in zip(cut['amplitude'], cut['speed_rpm'], strict=True)
                 if a is not None and math.isfinite(a)]
        top = max(pairs, default=(math.nan, math.nan))
        values = sorted(a for a, _ in pairs)
        median = values[len(values) // 2] if values else math.nan
        orders.append({'order': cut['order'], 'amplitude_max': top[0],
                       'speed_at_max_rpm': top[1], 'amplitude_median': median})
    speeds = [s for s in result['orders'][0]['speed_rpm'] if math.isfinite(s)]
    return {'bag': bag, 'status': 'ok', 'error': None, 'out': out,
            'samples': result['samples'], 'windows': result['windows'],
            'speed_min_rpm': min(speeds, default=math.nan),
            'speed_max_rpm': max(speeds, default=math.nan), 'orders': orders}


def failed_row(bag: str, out: str, error: Exception) -> dict:
    """The summary of a bag that could not be tracked: the error's one line."""
    return {'bag': bag, 'status': 'failed', 'error': str(error), 'out': out, 'samples': 0,
            'windows': 0, 'speed_min_rpm': math.nan, 'speed_max_rpm': math.nan, 'orders': []}


def write_summary(out: Path, rows: list[dict], orders: list[float]) -> list[Path]:
    """campaign.json ({"bags": rows, "tracked", "failed", "orders"}) and campaign.csv (a row
    per bag and order; a failed bag one row with its error) in ``out``, each whole."""
    summary = {'bags': rows, 'tracked': sum(r['status'] == 'ok' for r in rows),
               'failed': sum(r['status'] != 'ok' for r in rows), 'orders': list(orders)}
    text = dumps(summary)
    paths = [out / name for name in SUMMARY]
    write_file(paths[0], lambda stream: stream.write(text))
    write_file(paths[1], lambda stream: _write_rows(rows, stream))
    return paths


def _write_rows(rows, stream):
    writer = csv.writer(stream)
    writer.writerow(COLUMNS)
    for row in rows:
        head = [row[c] for c in COLUMNS[:8]]
        for cut in row['orders'] or [{}]:
            writer.writerow([_cell(v) for v in head + [cut.get(c) for c in COLUMNS[8:]]])


def _cell(value):
    """A CSV field: empty for a missing or non-finite number."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ''
    return value


def run_campaign(args: argparse.Namespace, bags: list[str], out: Path,
                 track: Callable[[argparse.Namespace, Path], dict]) -> int:
    """Every bag of a campaign tracked by ``track(args of the bag, its output folder)`` in
    ``args.workers`` processes (``run_jobs``), its files in a folder of its own under
    ``out``; the summary beside them. A bag that cannot be tracked is a row of the summary;
    InputError only if none can. Prints the summary (``--json``: as one object)."""
    jobs = [(bag, str(out / name)) for bag, name in zip(bags, folder_names(bags), strict=True)]
    bar = Progress('kdf orders: bags', len(jobs), 'bags', enabled=not args.no_progress)
    rows = run_jobs(functools.partial(_job, args, track), jobs, args.workers, bar.update)
    bar.close()
    files = write_summary(out, rows, args.orders)
    failed = [r for r in rows if r['status'] != 'ok']
    if len(failed) == len(rows):
        raise InputError('BAG', f'none of the {len(rows)} bags could be tracked (the first: '
                                f'{failed[0]["error"]}); summary {files[0]}')
    if args.json:
        print(dumps({'bags': rows, 'files': [str(f) for f in files]}))
        return 0
    for row in rows:
        print(f"{row['bag']}: " + (row['error'] if row['status'] != 'ok' else
                                   f"{row['samples']} samples, {row['windows']} windows"))
    print(f'{len(rows) - len(failed)} of {len(rows)} bags tracked; summary '
          + ' '.join(str(f) for f in files))
    return 0


def _job(args, track, job):
    """One bag of a campaign, in a worker: its summary row, or why it has none (its output
    folder then removed if it stayed empty)."""
    bag, folder = job
    one = argparse.Namespace(**{**vars(args), 'bag': bag, 'more_bags': []})
    try:
        return summary_row(bag, folder, track(one, output_folder(folder, '--out')))
    except (InputError, ResourceError) as error:
        with contextlib.suppress(OSError):
            Path(folder).rmdir()
        return failed_row(bag, folder, error)
