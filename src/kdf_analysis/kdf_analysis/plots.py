"""PNG plots of kdf results (matplotlib, no screen needed). Each is written whole or not at
all (``kdf_sim.common.outputs.written``): a full disk is an error and leaves no PNG."""
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib
import numpy as np
from numpy.typing import ArrayLike

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)

from kdf_sim.common.outputs import written  # noqa: E402

if TYPE_CHECKING:  # the plots take these results; they need not import their models
    from kdf_control.scheduling.table import LookupTable
    from kdf_sim.models.transfer import Transfer


def save(figure: 'plt.Figure', path: str | Path) -> None:
    """Lays out ``figure``, writes it to ``path`` as a PNG (whole or not at all) and closes
    it, also when the write fails or is interrupted."""
    try:
        figure.tight_layout()
        with written(path, 'wb') as stream:
            figure.savefig(stream, format='png', dpi=110)
    finally:
        plt.close(figure)


def transfer_plot(transfer: 'Transfer', path: str | Path) -> None:
    """psi - phi, psi', relative acceleration and the demanded against the recomputed
    torque over one period, for the result of ``kdf_sim.models.transfer.ideal_transfer``."""
    t = transfer
    degrees = t.phi * 180 / math.pi
    figure, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    title = (f'ideal transfer function: I = {t.inertia:g} kg m$^2$, '
             f'{t.speed * 30 / math.pi:.0f} rpm, period {t.period:.4g} rad')
    figure.suptitle(title if t.feasible else title + ': INFEASIBLE')
    axes[3].plot(degrees, t.demand, label='demand $M_c$ (mean removed)')
    if t.feasible:
        axes[0].plot(degrees, (t.psi - t.phi) * 1e3)
        axes[1].plot(degrees, t.dpsi)
        axes[2].plot(degrees, t.ddpsi * t.speed ** 2)
        axes[3].plot(degrees, t.recomputed_torque(), '--', label='recomputed by eq. 3')
    else:
        axes[0].text(0.5, 0.5, f'needs at least {t.min_feasible_speed * 30 / math.pi:.0f} rpm '
                               f'or {t.min_feasible_inertia:.4g} kg m$^2$',
                     transform=axes[0].transAxes, ha='center')
    axes[0].set_ylabel(r'$\psi - \varphi$ (mrad)')
    axes[1].set_ylabel(r"$\psi'$ (1)")
    axes[2].set_ylabel(r'$\ddot\psi - \ddot\varphi$ (rad/s$^2$)')
    axes[3].set_ylabel('torque (N m)')
    axes[3].set_xlabel(r'crank angle $\varphi$ (deg)')
    axes[3].legend()
    for axis in axes:
        axis.grid(True, alpha=0.3)
    save(figure, path)


def table_plot(table: 'LookupTable', path: str | Path) -> None:
    """The lookup table's two maps over speed and load: eccentricity (saturated points
    marked) and phase, and the main-order residual."""
    speed, load = table.speed_rpm, table.load * 100
    figure, axes = plt.subplots(1, 3, figsize=(15, 4.8), sharey=True)
    figure.suptitle(f'KDF lookup table for {table.engine}: '
                    f'e_max = {table.design.eccentricity_max * 1e3:g} mm, '
                    f'flywheel {table.design.masses.flywheel:g} kg m$^2$')
    maps = ((table.eccentricity.T * 1e3, 'eccentricity e (mm)', 'viridis'),
            (table.phase.T, r'phase $\beta$ (rad)', 'twilight'),
            (table.main_order_residual.T * 100, 'main-order residual (%)', 'magma'))
    for axis, (values, label, colours) in zip(axes, maps, strict=True):
        mesh = axis.pcolormesh(speed, load, values, shading='nearest', cmap=colours)
        figure.colorbar(mesh, ax=axis, label=label)
        axis.set_xlabel('speed (rpm)')
        axis.set_title(label)
    speed_grid, load_grid = np.meshgrid(speed, load, indexing='ij')
    axes[0].plot(speed_grid[table.saturated], load_grid[table.saturated], 'x', color='white',
                 markersize=4, label='saturated at e_max')
    axes[0].legend(loc='lower right', fontsize=8)
    axes[0].set_ylabel('load (%)')
    save(figure, path)


def synthesis_plot(phi: np.ndarray, demand: np.ndarray, fitted: np.ndarray, title: str,
                   path: str | Path) -> None:
    """Demanded against fitted compensation torque over one period, and what is left."""
    degrees = phi * 180 / math.pi
    figure, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    figure.suptitle(title)
    axes[0].plot(degrees, demand, label='demand (fluctuating engine torque)')
    axes[0].plot(degrees, fitted, '--', label='mechanism, fitted')
    axes[0].set_ylabel('torque (N m)')
    axes[0].legend(fontsize=8)
    axes[1].plot(degrees, demand - fitted, color='tab:red')
    axes[1].set_ylabel('residual (N m)')
    axes[1].set_xlabel(r'crank angle $\varphi$ (deg)')
    for axis in axes:
        axis.grid(True, alpha=0.3)
    save(figure, path)


LABELS = {'kdf_fixed': ('KDF, fixed e = e_max', 'tab:red', '-'),
          'kdf_scheduled': ('KDF, e and beta from the table', 'tab:green', '-'),
          'dmf': ('DMF', 'tab:blue', '-'), 'smf': ('single mass flywheel', 'tab:gray', '-'),
          'dmf_cpva': ('DMF with pendulum absorber', 'tab:purple', '-')}


def sweep_plot(result: dict, path: str | Path) -> None:
    """Fig. 6: main-order speed vibration over speed, one panel per load; the DMF also at
    the gearbox input (dashed)."""
    loads = result['loads']
    figure, axes = plt.subplots(1, len(loads), figsize=(7 * len(loads), 5), squeeze=False)
    for axis, entry in zip(axes[0], loads, strict=True):
        for device in entry['devices']:
            label, colour, style = LABELS[device['device']]
            axis.plot(device['speed_rpm'], device['crank_main_order_rpm'], style, color=colour,
                      label=f'{label}, crankshaft')
            if device['device'] in ('dmf', 'dmf_cpva'):
                axis.plot(device['speed_rpm'], device['gearbox_main_order_rpm'], '--',
                          color=colour, label=f'{label}, gearbox input')
        if entry.get('full_compensation_speed_rpm'):
            axis.axvline(entry['full_compensation_speed_rpm'], color='tab:red', alpha=0.3,
                         linestyle=':')
        axis.set_title(f'{result["engine"]}, load {100 * entry["load"]:.0f} %: '
                       f'order {result["order"]:g}')
        axis.set_xlabel('engine speed (rpm)')
        axis.set_ylabel('main-order speed amplitude (rpm)')
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=8)
    save(figure, path)


def chain_plot(result: dict, path: str | Path) -> None:
    """Vibratory torque (the sum of its order amplitudes) of every shaft of the crankshaft
    chain over speed, the flywheel shaft's resonance peak marked."""
    figure, axis = plt.subplots(figsize=(8, 5))
    for shaft in result['shafts']:
        axis.plot(shaft['speed_rpm'], shaft['vibratory_torque_nm'], label=shaft['name'])
    axis.axvline(result['peak_speed_rpm'], color='k', alpha=0.3, linestyle='--',
                 label=f'peak {result["peak_speed_rpm"]:.0f} rpm')
    axis.set_title(f'{result["engine"]}: vibratory shaft torque, '
                   f'load {100 * result["load"]:.0f} %; '
                   f'first mode {result["eigenfrequencies_hz"][0]:.1f} Hz')
    axis.set_xlabel('engine speed (rpm)')
    axis.set_ylabel(f'vibratory torque, sum of orders 0.5..{result["max_order"]:g} (N m)')
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=8, ncol=2)
    save(figure, path)


def runup_plot(controlled: tuple[np.ndarray, np.ndarray], baseline: tuple[np.ndarray, np.ndarray],
               summary: dict, path: str | Path) -> None:
    """Main-order crankshaft speed amplitude over the run-up, with control and with e = 0:
    the (speeds, amplitudes) curves of the two runs, the rest from the summary."""
    figure, axis = plt.subplots(figsize=(8, 5))
    for (speeds, amplitudes), colour, label in (
            (baseline, 'tab:gray', 'e = 0 (plain flywheel)'),
            (controlled, 'tab:green', 'KDF, e and beta from the lookup table (controller)')):
        axis.plot(speeds, amplitudes, color=colour, label=label)
    band = summary.get('compensable_range_rpm')
    title = f'run-up at full load: main order {summary["main_order"]:g} of the crankshaft speed'
    if band:
        axis.axvspan(band[0], band[1], color='tab:green', alpha=0.08, label='compensable range')
        title += (f'\nreduction {summary["reduction_db"]:.1f} dB '
                  f'over {band[0]:.0f}-{band[1]:.0f} rpm')
    axis.set_title(title)
    axis.set_xlabel('crankshaft speed (rpm)')
    axis.set_ylabel('main-order amplitude (rpm)')
    axis.grid(True, alpha=0.3)
    axis.legend()
    save(figure, path)


def order_map_plot(speed_rpm: np.ndarray, orders: np.ndarray, amplitudes: np.ndarray, title: str,
                   unit: str, path: str | Path) -> None:
    """Order map: order against speed, colour = amplitude [window, order] (engine orders are
    the vertical lines of constant order here; campbell_plot shows them against frequency)."""
    figure, axis = plt.subplots(figsize=(8, 5))
    order = np.argsort(speed_rpm)
    mesh = axis.pcolormesh(orders, speed_rpm[order], amplitudes[order], shading='nearest',
                           cmap='viridis')
    figure.colorbar(mesh, ax=axis, label=f'amplitude ({unit})')
    axis.set_xlabel('order')
    axis.set_ylabel('speed (rpm)')
    axis.set_title(f'order map: {title}')
    save(figure, path)


def campbell_plot(speed_rpm: ArrayLike, orders: ArrayLike, amplitudes: ArrayLike, title: str,
                  unit: str, path: str | Path, line_orders: Iterable[float] = (),
                  modes: Sequence[tuple[str, ArrayLike, ArrayLike]] | None = None) -> None:
    """Campbell view: frequency against speed, each tracked order a track of dots coloured by
    amplitude (none if ``speed_rpm`` is empty), engine-order lines ``f = k n / 60`` for
    ``line_orders``, and eigenfrequencies: ``modes`` is a list of ``(label, speed_rpm[],
    eigenfrequencies_hz[speed][mode])``, one colour each."""
    figure, axis = plt.subplots(figsize=(8, 5))
    speed_rpm = np.asarray(speed_rpm, dtype=float)
    top_speed = speed_rpm.max() if speed_rpm.size else 0.0
    top_frequency = 0.0
    if speed_rpm.size:
        frequency = np.asarray(orders, dtype=float)[None, :] * speed_rpm[:, None] / 60.0
        dots = axis.scatter(np.repeat(speed_rpm, len(orders)), frequency.ravel(),
                            c=np.asarray(amplitudes, dtype=float).ravel(), s=6, cmap='viridis')
        figure.colorbar(dots, ax=axis, label=f'amplitude ({unit})')
        top_frequency = float(frequency.max())
    # Six colours: a seventh model would be left out, as it always was.
    for colour, (label, mode_speed, eigenfrequencies) in zip(('r', 'b', 'g', 'm', 'c', 'y'),
                                                             modes or (), strict=False):
        mode_speed = np.asarray(mode_speed, dtype=float)
        eigenfrequencies = np.asarray(eigenfrequencies, dtype=float)
        top_speed = max(top_speed, mode_speed.max())
        top_frequency = max(top_frequency, 1.1 * float(eigenfrequencies.max()))
        for j in range(eigenfrequencies.shape[1]):
            axis.plot(mode_speed, eigenfrequencies[:, j], f'{colour}--', linewidth=1.2,
                      label=label if j == 0 else None)
    span = np.array([0.0, top_speed or 1.0])
    for k in line_orders:
        axis.plot(span, k * span / 60.0, 'k-', linewidth=0.7, alpha=0.5)
        end = min(span[1], 60.0 * top_frequency / k) if top_frequency else span[1]
        axis.annotate(f'{k:g}', (end, k * end / 60.0), fontsize=8, alpha=0.7)
    if modes:
        axis.legend(loc='upper left', fontsize=8)
    axis.set_xlim(span)
    axis.set_ylim(0.0, (top_frequency or 1.0) * 1.05)
    axis.set_xlabel('speed (rpm)')
    axis.set_ylabel('frequency (Hz)')
    axis.set_title(f'Campbell view: {title}')
    save(figure, path)


def rig_validation_plot(result: dict, path: str | Path) -> None:
    """The paper's Fig. 9: (a) torque over time, measured and simulated; (b) the 1.5th and 3rd
    order of the torque over speed, with the speeds where they meet the first eigenfrequency."""
    figure, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5))
    trace = result['trace']
    left.plot(trace['time_s'], trace['measured'], '-', linewidth=1.0, label='measurement')
    left.plot(trace['time_s'], trace['simulated'], '--', linewidth=1.0, label='simulation')
    left.set_xlabel('time (s)')
    left.set_ylabel('torque (N m)')
    left.set_title(f"(a) {trace['speed_rpm']:.0f} rpm, e = {1e3 * trace['eccentricity']:.1f} mm")
    left.grid(True, alpha=0.3)
    left.legend()
    for cut in result['orders']:
        line, = right.plot(cut['speed_rpm'], cut['measured'], '.', markersize=3,
                           label=f"order {cut['order']:g}, measurement")
        right.plot(cut['speed_rpm'], cut['simulated'], '-', color=line.get_color(), linewidth=1.0,
                   label=f"order {cut['order']:g}, simulation")
    low = min(min(c['speed_rpm']) for c in result['orders'])
    high = max(max(c['speed_rpm']) for c in result['orders'])
    for order, speed in result['resonance_speed_rpm'].items():
        if low <= speed <= high:
            right.axvline(speed, color='r', linestyle=':', linewidth=1.0)
            right.annotate(f"{result['eigenfrequency_hz']:.0f} Hz (order {order})",
                           (speed, right.get_ylim()[1]), fontsize=8, ha='right', va='top',
                           rotation=90)
    right.set_xlabel('speed (rpm)')
    right.set_ylabel('amplitude (N m)')
    right.set_title('(b) order tracking of the torque')
    right.grid(True, alpha=0.3)
    right.legend(fontsize=8)
    save(figure, path)


def order_cuts_plot(cuts: Iterable[dict], title: str, unit: str, path: str | Path) -> None:
    """Amplitude of chosen orders against speed: ``cuts`` are {order, speed_rpm[],
    amplitude[]}."""
    figure, axis = plt.subplots(figsize=(8, 5))
    for cut in cuts:
        axis.plot(cut['speed_rpm'], cut['amplitude'], '.', markersize=3,
                  label=f'order {cut["order"]:g}')
    axis.set_xlabel('speed (rpm)')
    axis.set_ylabel(f'amplitude ({unit})')
    axis.set_title(f'order cuts: {title}')
    axis.grid(True, alpha=0.3)
    axis.legend()
    save(figure, path)


def memory_plot(samples: Sequence[tuple[float, dict[str, float]]], names: Iterable[str],
                title: str, path: str | Path) -> None:
    """Resident memory (MB) of each process over the run's wall time: ``samples`` are
    (time s, {name: MB})."""
    figure, axis = plt.subplots(figsize=(8, 4.5))
    times = [t for t, _ in samples]
    for name in names:
        axis.plot(times, [rss[name] for _, rss in samples], label=name)
    axis.set_title(title)
    axis.set_xlabel('wall time (s)')
    axis.set_ylabel('resident memory (MB)')
    axis.legend()
    axis.grid(True, alpha=0.3)
    save(figure, path)
