"""The benchmark of project files: reading and checking one (the schema, the engine's
calibration, the KDF's assembly), and ``kdf project check``'s summary of it."""
from kdf_analysis.bench.compute import best_time


def bench_project(quick):
    """Rows: a built-in project file read and checked with the models it describes built,
    for a single-zone engine with a rigid crankshaft and a measured trace on a lumped one; and
    the check's summary (torques at three speeds, eigenfrequencies)."""
    from kdf_analysis.app.project import check_summary
    from kdf_sim.project.build import read_project
    from kdf_sim.project.builtins import builtin_path
    rows = []
    for name in ('i4_2l0_turbo_diesel', 'mendes2008_6cyl'):
        path = builtin_path(name)

        def load(path=path):
            loaded = read_project(path)
            loaded.engine(), loaded.design(), loaded.crankshaft(), loaded.driveline()
            return loaded
        rows.append({'name': f'project {name}: read, checked, models built',
                     'figure': best_time(load, 3), 'unit': 's', 'target': '< 1'})
        loaded = load()
        rows.append({'name': f'kdf project check {name}: the summary',
                     'figure': best_time(lambda loaded=loaded: check_summary(loaded), 3),
                     'unit': 's', 'target': '< 2'})
    return rows
