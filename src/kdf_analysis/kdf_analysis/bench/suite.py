"""``kdf bench``: the project's speed figures, measured on this machine in one run.

Each benchmark returns rows: what was measured, the figure and its unit, the target, and a
baseline measured in the same run where there is one (with the ratio figure / baseline)."""
from kdf_analysis.bench.block_graph import bench_block_graph, bench_block_rate_limit
from kdf_analysis.bench.cluster import bench_cluster
from kdf_analysis.bench.compute import (
    bench_estimation,
    bench_integrator,
    bench_orders,
    bench_rig,
    bench_sweep,
    bench_table,
    bench_transfer,
)
from kdf_analysis.bench.crankshaft import bench_crankshaft
from kdf_analysis.bench.design import bench_design
from kdf_analysis.bench.foxglove import bench_live_view
from kdf_analysis.bench.one_process import bench_graph
from kdf_analysis.bench.orders import bench_live_orders, bench_order_accuracy, bench_order_methods
from kdf_analysis.bench.project import bench_project
from kdf_analysis.bench.rigdata import bench_rigdata
from kdf_analysis.bench.rigdata_import import bench_rigdata_import
from kdf_analysis.bench.three_processes import bench_graph_processes
from kdf_analysis.bench.vold_kalman import bench_vold_kalman
from kdf_sim.common.validation import InputError

BENCHMARKS = (bench_transfer, bench_table, bench_orders, bench_order_methods,
              bench_live_orders, bench_order_accuracy, bench_vold_kalman, bench_integrator,
              bench_sweep, bench_crankshaft, bench_project, bench_design, bench_rig,
              bench_estimation, bench_rigdata, bench_rigdata_import, bench_cluster, bench_graph,
              bench_graph_processes, bench_block_graph, bench_block_rate_limit,
              bench_live_view)


def names() -> list[str]:
    """The benchmarks' names, as ``--only`` takes them (``bench_transfer``: ``transfer``)."""
    return [b.__name__.removeprefix('bench_') for b in BENCHMARKS]


def selected(only: list[str] | None = None) -> tuple:
    """The benchmarks named in ``only`` (all when None), in the suite's order; InputError
    naming ``--only`` for a name that is not one."""
    if only is None:
        return BENCHMARKS
    known = names()
    unknown = [name for name in only if name not in known]
    if unknown or not only:
        raise InputError('--only', f'{", ".join(unknown) or "nothing"} is not a benchmark; '
                                   f'they are: {", ".join(known)}')
    return tuple(b for b, name in zip(BENCHMARKS, known, strict=True) if name in only)


def run(quick=False, progress=None, only=None):
    """The rows of the benchmarks ``only`` names (default all); ``progress(benchmarks done,
    benchmarks)``."""
    benchmarks = selected(only)
    rows = []
    for i, benchmark in enumerate(benchmarks):
        rows.extend(benchmark(quick))
        if progress:
            progress(i + 1, len(benchmarks))
    return rows


def format_rows(rows):
    """The table of ``kdf bench``: one line per row."""
    lines = [f'{"benchmark":58} {"figure":>12} {"unit":24} {"target":>30} {"baseline":>10} '
             f'{"ratio":>7}']
    for r in rows:
        baseline = f'{r["baseline"]:.4g}' if 'baseline' in r else '-'
        ratio = f'{r["ratio"]:.2f}' if 'ratio' in r else '-'
        lines.append(f'{r["name"]:58} {r["figure"]:12.4g} {r["unit"]:24} {r["target"]:>30} '
                     f'{baseline:>10} {ratio:>7}')
    return '\n'.join(lines)
