"""The benchmark of ``kdf design``: sizing the KDF for the 2.0 l diesel on default bounds and
a uniform map, and the lookup table of the design it chooses."""
import os
import time

import numpy as np

MAP_SPEED_RPM = np.linspace(1000, 4000, 31)
MAP_LOAD = np.linspace(0, 1, 11)


def bench_design(quick):
    """Rows: the sizing's wall time on two processes and on one (quick: 20 generations
    instead of the default), the chosen design's residual and crankshaft irregularity
    against the built-in design's, and its 30 x 11 table's time."""
    from kdf_control.scheduling.sizing import GENERATIONS, OperatingMap, SizingBounds, size_kdf
    from kdf_control.scheduling.table import build_table
    from kdf_sim.models.designs import I4_DESIGN
    from kdf_sim.models.engines import builtin_engine
    workers = min(2, os.cpu_count() or 1)
    engine = builtin_engine(I4_DESIGN.engine)
    generations = 20 if quick else GENERATIONS
    operating_map = OperatingMap(MAP_SPEED_RPM, MAP_LOAD)
    seconds = {}
    for processes in (1, workers):
        started = time.perf_counter()
        front = size_kdf(engine, I4_DESIGN, operating_map, workers=processes,
                         generations=generations)
        seconds[processes] = time.perf_counter() - started
    chosen = front.points[front.chosen]
    started = time.perf_counter()
    build_table(chosen.design, np.linspace(1000, 4000, 30), np.linspace(0, 1, 11),
                workers=workers, engine=engine)
    table = time.perf_counter() - started
    baseline = front.baseline
    return [
        {'name': f'kdf design i4 31 x 11 map, {generations} generations, {workers} processes',
         'figure': seconds[workers], 'unit': 's', 'target': '< 300 on 2 cores',
         'baseline': seconds[1], 'baseline_name': 'one process',
         'ratio': seconds[workers] / seconds[1]},
        {'name': f'kdf design i4: chosen residual ({chosen.added_inertia:.3g} kg m^2)',
         'figure': chosen.residual, 'unit': 'N m (weighted RMS)', 'target': '<= built-in',
         'baseline': baseline.residual, 'baseline_name': 'built-in I4_DESIGN',
         'ratio': chosen.residual / baseline.residual},
        {'name': 'kdf design i4: chosen crankshaft irregularity, worst map point',
         'figure': chosen.max_irregularity, 'unit': '(w_max - w_min) / w_mean',
         'target': f'<= {SizingBounds().irregularity_limit:g} (irregularity_limit)',
         'baseline': baseline.max_irregularity, 'baseline_name': 'built-in I4_DESIGN',
         'ratio': chosen.max_irregularity / baseline.max_irregularity},
        {'name': 'lookup table 30 x 11 of the chosen design', 'figure': table, 'unit': 's',
         'target': '< 30 (30 x 11)'},
    ]
