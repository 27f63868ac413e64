"""The benchmark of the crankshaft check: the 63-speed sweep of ``mendes2008_6cyl``'s 9-inertia
crankshaft (1000 .. 2550 rpm in steps of 25, the article's grid) by harmonic balance, against
openTorsion's linear forced response of the same crankshaft with the same forcing (if it is
installed), and one speed of the time-domain steady state it replaces."""
import numpy as np

from kdf_analysis.bench.compute import best_time

SPEEDS_RPM = [float(n) for n in np.arange(1000.0, 2575.0, 25.0)]


def peer_sweep(engine, crankshaft, speeds_rpm):
    """openTorsion's vibratory torques (sum of orders 0.5 .. 12, N m per shaft) of
    ``crankshaft`` over ``speeds_rpm``: the cylinders' gas torques of the chain model split
    into their orders at each speed, the loss factor evaluated at each order (its ICE
    example's method), constant inertias; the dynamometer left out (a free crankshaft)."""
    import opentorsion as ot

    from kdf_sim.common.units import RPM
    from kdf_sim.dynamics.drivetrain import build_crankshaft_chain
    model = build_crankshaft_chain(engine, crankshaft, speeds_rpm[0] * RPM)
    disks = [ot.Disk(i, model.inertia[i] + float(np.sum(model.vi_values[model.vi_node == i]
                                                         .mean(axis=1))), c=model.damping[i])
             for i in range(model.n)]
    shafts = [ot.Shaft(k, k + 1, None, None, k=s, I=0.0)
              for k, s in enumerate(crankshaft.stiffnesses)]
    assembly = ot.Assembly(shafts, disk_elements=disks)
    stiffness, absolute = assembly.K, assembly.C
    orders = np.arange(1, 25) / 2
    rows = []
    for n in speeds_rpm:
        model.set_operating_point(n * RPM, 1.0)
        frequencies = orders * n * RPM
        excitation = ot.PeriodicExcitation(assembly.dofs, frequencies)
        for node, offset, table in zip(model.tt_node, model.tt_offset, model.tt_tables,
                                       strict=True):
            size = table.size
            c = np.fft.rfft(table)[1:25] * 2 / size * np.exp(-0.5j * np.arange(1, 25) * offset)
            excitation.add_sines(int(node), frequencies, np.abs(c), np.angle(c))
        _, total = assembly.vibratory_torque(
            excitation, C_func=lambda w: crankshaft.loss_factor / w * stiffness + absolute)
        rows.append(total)
    return np.array(rows)


def bench_crankshaft(quick: bool) -> list[dict]:
    """Rows: the harmonic-balance sweep (baseline openTorsion's, if importable), the same
    sweep with the peaks refined as ``kdf sweep --device none`` does, and one speed of the
    time-domain steady state."""
    from kdf_sim.dynamics.sweep import _chain_time_point, chain_sweep
    from kdf_sim.models.crankshaft import MENDES_CRANKSHAFT
    from kdf_sim.models.engines import builtin_engine
    engine = builtin_engine('mendes2008_6cyl')
    repeats = 1 if quick else 3
    chain_sweep(engine, MENDES_CRANKSHAFT, SPEEDS_RPM[:2], 1.0)  # compiled before timing
    sweep = best_time(lambda: chain_sweep(engine, MENDES_CRANKSHAFT, SPEEDS_RPM, 1.0,
                                          peak_tolerance_rpm=None), repeats)
    row = {'name': f'crankshaft sweep, harmonic balance, {len(SPEEDS_RPM)} speeds '
                   '(mendes2008_6cyl, 9 inertias, variable inertia kept)',
           'figure': sweep, 'unit': 's', 'target': '<= 2 x openTorsion (ratio >= 0.5)'}
    try:
        import opentorsion  # noqa: F401
    except ImportError:
        row['baseline_name'] = 'openTorsion not installed'
    else:
        peer = best_time(lambda: peer_sweep(engine, MENDES_CRANKSHAFT, SPEEDS_RPM), repeats)
        row.update(baseline=peer, baseline_name='openTorsion 0.3.2, linear, 24 orders',
                   ratio=peer / sweep)
    refined = {}

    def run_refined():
        refined.update(chain_sweep(engine, MENDES_CRANKSHAFT, SPEEDS_RPM, 1.0))
    seconds = best_time(run_refined, repeats)
    count = len(refined['shafts'][0]['speed_rpm'])
    time_domain = best_time(lambda: _chain_time_point(
        (engine, MENDES_CRANKSHAFT, 2000.0, 1.0, 12.0)), 1)
    return [row,
            {'name': f'crankshaft sweep as kdf sweep --device none: peaks refined to 5 rpm '
                      f'({count} speeds)', 'figure': seconds, 'unit': 's', 'target': '-'},
            {'name': 'crankshaft steady state, time domain (the check), one speed (2000 rpm)',
             'figure': time_domain, 'unit': 's', 'target': '-'}]
