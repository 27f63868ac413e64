"""The main job (``kdf run``): a full-load run-up of the built-in engine with the KDF
scheduled by the controller from the lookup table, against the same run-up with e = 0,
from the live order tracks of the crankshaft speed."""
import math

import numpy as np
from rclpy.parameter import Parameter

from kdf_analysis.graph import inprocess as graph
from kdf_analysis.graph.domain import graph_domain
from kdf_control.scheduling.lookup import Lookup
from kdf_control.scheduling.table import build_table, write_table
from kdf_sim.common.outputs import ResourceError, output_file, output_folder
from kdf_sim.common.validation import InputError
from kdf_sim.models.designs import builtin_design


def settle_time(scenario):
    """End of the scenario's first hold (s): the start-up transient of the graph is over."""
    times, speeds = scenario['profile.time'], scenario['profile.speed_rpm']
    for k in range(1, len(times)):
        if speeds[k] != speeds[0]:
            return float(times[k - 1])
    return 0.0


def compensable_range(lookup, load=1.0):
    """Speeds (rpm) at which the table's eccentricity is below e_max at ``load``: where the
    mechanism can compensate (from the lowest such grid speed to the table's end)."""
    start = lookup.full_compensation_speed(load)
    return None if start is None else (start, float(lookup.speed_rpm[-1]))


def settled_curve(run, settle):
    """(speeds in rpm, main-order amplitudes in rpm) of a run's order tracks after ``settle``
    (s: the start-up transient left out), in order of speed."""
    after = np.asarray(run['track_time_s']) >= settle
    speeds = np.asarray(run['speed_rpm'])[after]
    order = np.argsort(speeds)
    return speeds[order], np.asarray(run['crank_main_order_rpm'])[after][order]


def reduction_db(on, off, band):
    """20 log10 of the RMS main-order amplitude with e = 0 over that with control, the
    settled curves ``on`` and ``off`` both on a common speed grid within ``band`` (rpm)."""
    grid = np.linspace(band[0], band[1], 200)
    a, b = np.interp(grid, *off), np.interp(grid, *on)
    return float(20 * math.log10(np.sqrt(np.mean(a ** 2)) / np.sqrt(np.mean(b ** 2))))


def main_job(ros_args, out_dir, scenario=None, table_path=None, baseline=True, progress=True,
             config=None, project=None, extra=()):
    """Returns (exit code, summary). Writes the table (unless given), the plot, into
    ``out_dir``; both checked before any work. The graph runs on a ROS domain of its own
    (``graph_domain``, reserved first: a run refused there has done no work). A run that
    measured nothing is an error (``check_measured``); ``config`` names the scenario's file,
    if any, for that message. ``extra``: more nodes for each run's graph (``graph.run``)."""
    out = output_folder(out_dir, '--out')
    plot = output_file(out / 'kdf_runup.png', '--out')
    if table_path is None:
        table_path = output_file(out / 'kdf_table.yaml', '--out')
        build = True
    else:
        build = False
    scenario = graph.BUILTIN_SCENARIO if scenario is None else scenario
    analysis, limits = (), []
    if project is not None:  # the project's powertrain, its main order tracked
        scenario = {**scenario, 'project': project.source}
        order = project.engine().main_order
        analysis = (Parameter('orders', value=[order, 2 * order]),)
        if project.design() is not None:  # the controller commands the mechanism's travel
            limits = [Parameter('limits.eccentricity_max',
                                value=project.design().eccentricity_max)]
        if table_path is None and project.table_path() is not None:
            table_path, build = project.table_path(), False
    with graph_domain():
        if build:
            design = builtin_design('i3_1l0_turbo') if project is None else project.design()
            engine = None if project is None else project.engine()
            if design is None:
                raise InputError('--project', f'{project.name} has no kdf section: size one '
                                              'with kdf design')
            write_table(build_table(design, np.linspace(600, 4000, 30), np.linspace(0, 1, 11),
                                    engine=engine), table_path)
        lookup = Lookup.from_file(table_path)
        code, summary, off = runs(ros_args, scenario, table_path, baseline, progress, config,
                                  analysis, limits, extra)
    if off is None:
        return code, summary
    summary['baseline'] = {k: off[k] for k in ('control_mode', 'track_time_s', 'speed_rpm',
                                               'crank_main_order_rpm', 'sim_time_s',
                                               'wall_time_s', 'interrupted')}
    summarise_reduction(summary, off, lookup, scenario)
    summary['table'] = str(table_path)
    from kdf_analysis.plots import runup_plot
    runup_plot(settled_curve(summary, summary['settle_time_s']),
               settled_curve(off, summary['settle_time_s']), summary, plot)
    summary['plot'] = str(plot)
    return 0, summary


def runs(ros_args, scenario, table_path, baseline, progress, config, analysis=(), limits=(),
         extra=()):
    """The controlled run and (with ``baseline``, unless the first was stopped) the run with
    e = 0: (exit code, summary, the baseline's summary or None)."""
    lookup_mode = [Parameter('mode', value='lookup'),
                   Parameter('table_file', value=str(table_path)), *limits]
    code, summary = graph.run(ros_args, scenario, lookup_mode, progress,
                              'kdf run (KDF scheduled)', analysis, extra)
    if summary is not None:
        summary['settle_time_s'] = settle_time(scenario)
    if code or summary['interrupted']:
        return code, summary, None
    check_measured(summary, 'kdf run (KDF scheduled)', ros_args, config)
    if not baseline:
        return code, summary, None
    code, off = graph.run(ros_args, scenario, [Parameter('mode', value='off')], progress,
                          'kdf run (e = 0)', analysis, extra)
    if code:
        return code, summary, None
    if not off['interrupted']:
        check_measured(off, 'kdf run (e = 0)', ros_args, config)
    return code, summary, off


def summarise_reduction(summary, off, lookup, scenario):
    """``compensable_range_rpm`` and ``reduction_db`` of the controlled run ``summary`` against
    the run with e = 0 ``off`` (None where the run-up does not reach the compensable range)."""
    on = settled_curve(summary, summary['settle_time_s'])
    off_curve = settled_curve(off, summary['settle_time_s'])
    band = compensable_range(lookup, max(scenario.get('profile.load', [1.0])))
    top = max(scenario['profile.speed_rpm'])
    if band and band[0] < top and summary['speed_rpm'] and off['speed_rpm']:
        band = (band[0], min(band[1], top))
        summary['compensable_range_rpm'] = list(band)
        summary['reduction_db'] = reduction_db(on, off_curve, band)
    else:
        summary['compensable_range_rpm'] = None
        summary['reduction_db'] = None


def check_measured(summary, label, ros_args, config):
    """An error unless the run measured something: order tracks and commands that answered
    the sim's samples. InputError when the command's ROS arguments or scenario file may be
    the cause (a remap that leaves a node without input, a run too short for a window),
    ResourceError otherwise (the graph's messages do not arrive on this machine)."""
    m = summary['messages']
    missing = []
    if not m['order_tracks']:
        missing.append(f"no order track (the analysis node received {m['joint_states']} of "
                       f"{m['drivetrain_torques']} samples on joint_states; a track needs a "
                       'window of shaft angle, 4 pi rad by default)')
    if not m['actuator_command']:
        missing.append(f"no command answered a sample (the controller received "
                       f"{m['engine_state']} of {m['/clock']} engine states)")
    if not missing:
        return
    text = f'{label} measured nothing: ' + '; '.join(missing)
    if len(ros_args) > 1:
        raise InputError('--ros-args', f'{text}: check the remaps and parameters')
    if config:
        raise InputError('--config', f'{text}: check the scenario of {config}')
    raise ResourceError(text)
