"""PNG plots of ``kdf design``: the Pareto front, and the engine's main order against what
the chosen design leaves of it over the operating map. Written whole or not at all
(``kdf_analysis.plots.save``)."""
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from kdf_analysis.plots import plt, save

if TYPE_CHECKING:  # the plots take the front; they need not import the sizing
    from kdf_control.scheduling.sizing import Front

FLOOR_DB = 60.0  # dB below the engine's largest main order: the floor of the map plot


def front_plot(front: 'Front', path: str | Path) -> None:
    """Residual main order (weighted RMS over the map, N m) against added inertia (kg m^2)
    of the front's designs, the chosen one and the baseline marked; infeasible points (only
    when no design keeps the limits) hollow."""
    figure, axis = plt.subplots(figsize=(8, 5.5))
    inertia = np.array([p.added_inertia for p in front.points])
    residual = np.array([p.residual for p in front.points])
    feasible = np.array([p.feasible for p in front.points])
    axis.plot(inertia, residual, '-', color='tab:blue', alpha=0.4)
    axis.plot(inertia[feasible], residual[feasible], 'o', color='tab:blue', markersize=4,
              label='Pareto front')
    if not feasible.all():
        axis.plot(inertia[~feasible], residual[~feasible], 'o', mfc='none', color='tab:red',
                  label='infeasible (limits not kept)')
    chosen = front.points[front.chosen]
    axis.plot(chosen.added_inertia, chosen.residual, '*', color='tab:green', markersize=16,
              label=f'chosen: {chosen.residual:.3g} N m, {chosen.added_inertia:.3g} kg m$^2$')
    if front.baseline is not None:
        b = front.baseline
        axis.plot(b.added_inertia, b.residual, 's', color='tab:orange', markersize=9,
                  label=f'baseline: {b.residual:.3g} N m, {b.added_inertia:.3g} kg m$^2$')
    if front.engine_residual > 0:
        axis.axhline(front.engine_residual, color='tab:gray', linestyle=':',
                     label=f'engine alone: {front.engine_residual:.3g} N m')
    axis.set_yscale('log')
    axis.set_xlabel('added inertia: mean reduced inertia at the crankshaft (kg m$^2$)')
    axis.set_ylabel('main-order residual, weighted RMS over the map (N m)')
    axis.set_title(f'KDF sizing for {chosen.design.engine}: {len(front.points)} designs, '
                   f'{front.evaluations} evaluations, {front.seconds:.0f} s')
    axis.grid(True, which='both', alpha=0.3)
    axis.legend(fontsize=8)
    save(figure, path)


def compensated_map_plot(engine_main_order_amplitude_grid: ArrayLike, residual_grid: ArrayLike,
                         speed_rpm: ArrayLike, load: ArrayLike, path: str | Path) -> None:
    """The engine's main-order amplitude and the residual with the design (grids of speeds x
    loads, N m) in dB re 1 N m on one colour scale, and the reduction (dB); values more than
    FLOOR_DB below the engine's largest are shown at that floor."""
    engine = np.asarray(engine_main_order_amplitude_grid, dtype=float)
    residual = np.asarray(residual_grid, dtype=float)
    speed, load = np.asarray(speed_rpm, dtype=float), 100 * np.asarray(load, dtype=float)
    floor = max(float(np.max(engine)), 1e-12) * 10 ** (-FLOOR_DB / 20)
    engine_db = 20 * np.log10(np.maximum(engine, floor))
    residual_db = 20 * np.log10(np.maximum(residual, floor))
    figure, axes = plt.subplots(1, 3, figsize=(16, 4.8), sharey=True)
    low, high = float(np.min(residual_db)), float(np.max(engine_db))
    panels = ((engine_db, 'engine main order (dB re 1 N m)', 'magma', (low, high)),
              (residual_db, 'residual with the KDF (dB re 1 N m)', 'magma', (low, high)),
              (engine_db - residual_db, 'reduction (dB)', 'viridis', (None, None)))
    for axis, (values, label, colours, (vmin, vmax)) in zip(axes, panels, strict=True):
        mesh = axis.pcolormesh(speed, load, values.T, shading='nearest', cmap=colours,
                               vmin=vmin, vmax=vmax)
        figure.colorbar(mesh, ax=axis, label=label)
        axis.set_title(label)
        axis.set_xlabel('speed (rpm)')
    axes[0].set_ylabel('load (%)')
    save(figure, path)
