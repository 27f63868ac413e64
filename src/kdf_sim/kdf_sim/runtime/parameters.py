"""The sim's parameters as data (``PARAMETERS``, declared on the node by
``kdf_sim.ros.parameters.declare``), and the simulation they configure."""
import re

from kdf_sim.common.config import load_config
from kdf_sim.common.parameters import ParameterSpec
from kdf_sim.common.validation import InputError
from kdf_sim.dynamics.drivetrain import DEVICES, Driveline
from kdf_sim.dynamics.modes import linear_modes
from kdf_sim.dynamics.simulation import Simulation, actuators
from kdf_sim.dynamics.steady import MAX_STEP
from kdf_sim.models.designs import DESIGNS, builtin_design
from kdf_sim.models.engine import HarmonicTorque
from kdf_sim.models.engines import ENGINES, builtin_engine
from kdf_sim.models.profile import Profile, scenario_from_config

# The torque of engine 'harmonic': a 3-cylinder-like mean and 1.5th and 3rd orders (N m).
DEFAULT_TORQUE = {'mean': 170.0, 'orders': [1.5, 3.0], 'amplitudes': [350.0, 90.0],
                  'phases': [0.0, 0.0]}
DEFAULT_DESIGN = 'i3_1l0_turbo'  # for an engine without a built-in design

PARAMETERS = [
    ParameterSpec('engine', 'i3_1l0_turbo',
                  f'Engine: {", ".join(sorted(ENGINES))} or harmonic (torque.*)', read_only=True),
    ParameterSpec('device', 'kdf', f'Flywheel: {", ".join(DEVICES)}', read_only=True),
    ParameterSpec('design', '',
                  "KDF design (built-in, by engine name); empty = the engine's, else i3_1l0_turbo",
                  read_only=True),
    ParameterSpec('load_side', 'dyno',
                  'Load: dyno (holds the profile speed) or vehicle (road load; profile load only)',
                  read_only=True),
    ParameterSpec('scenario_file', '',
                  'YAML file whose run: section (profile, duration) replaces profile.* and '
                  'duration', read_only=True),
    ParameterSpec('publish_rate', 1000.0, 'Rate of published samples (Hz of sim time)',
                  1.0, 100000.0, read_only=True),
    ParameterSpec('step_size', MAX_STEP,
                  'Largest integrator step (s); each publish period is split into equal RK4 steps',
                  1e-7, 1e-2, read_only=True),
    ParameterSpec('real_time_factor', 0.0,
                  'Sim seconds per wall second; 0 = as fast as possible', 0.0, 1000.0),
    ParameterSpec('duration', 0.0,
                  'Sim time after which the node stops (s); 0 = run until stopped', 0.0, 1e6,
                  read_only=True),
    ParameterSpec('control_rate', 0.0,
                  'Rate of engine_state, actuator_state and /clock (Hz of sim time; a divisor of '
                  'publish_rate); 0 = publish_rate', 0.0, 100000.0, read_only=True),
    ParameterSpec('joint_states_rate', 0.0,
                  'Rate of joint_states and drivetrain_torques (Hz of sim time; a divisor of '
                  'publish_rate: every n-th sample, not filtered); 0 = publish_rate', 0.0,
                  100000.0, read_only=True),
    ParameterSpec('block_rate', 100.0,
                  'Rate of sample_blocks (Hz of sim time: blocks of publish_rate / block_rate '
                  'samples, rounded); 0 = no blocks', 0.0, 100000.0, read_only=True),
    ParameterSpec('diagnostics_period', 1.0,
                  'Period of the status on /diagnostics (s of sim time)', 0.001, 3600.0,
                  read_only=True),
    ParameterSpec('wait_subscribers', 0.0,
                  'Start once engine_state, and joint_states and sample_blocks together, have '
                  'this many subscribers (and 0.5 s more: discovery runs both ways); 0 = at once',
                  0.0, 100.0, read_only=True),
    ParameterSpec('dyno_bandwidth', 1.0, 'Bandwidth of the dynamometer speed control (Hz)',
                  1e-3, 100.0, read_only=True),
    ParameterSpec('engine_gain', 1.0,
                  "Factor on the engine's gas torque: an engine unlike the model the table was "
                  'made for', 0.0, 10.0, read_only=True),
    ParameterSpec('torque.mean', DEFAULT_TORQUE['mean'], 'Mean engine torque at full load (N m)',
                  -1e5, 1e5, read_only=True),
    ParameterSpec('actuator.eccentricity_max', 0.0,
                  "End of travel of the eccentricity e (m); 0 = the design's e_max", 0.0, 1.0,
                  read_only=True),
    ParameterSpec('actuator.eccentricity_rate_limit', 0.02, 'Largest rate of e (m/s)',
                  1e-9, 100.0, read_only=True),
    ParameterSpec('actuator.phase_rate_limit', 3.0, 'Largest rate of the phase beta (rad/s)',
                  1e-9, 1000.0, read_only=True),
    ParameterSpec('actuator.time_constant', 0.02, 'Time constant of both actuators (s)',
                  1e-6, 100.0, read_only=True),
    ParameterSpec('profile.time', [0.0], 'Breakpoint times of the operating profile (s)',
                  read_only=True),
    ParameterSpec('profile.speed_rpm', [2000.0], 'Engine speed at each breakpoint (rpm)',
                  read_only=True),
    ParameterSpec('profile.load', [1.0],
                  'Engine load at each breakpoint (fraction of full load, 0..1)', read_only=True),
    ParameterSpec('torque.orders', DEFAULT_TORQUE['orders'],
                  'Orders of the engine torque harmonics (1)', read_only=True),
    ParameterSpec('torque.amplitudes', DEFAULT_TORQUE['amplitudes'],
                  'Amplitudes at full load (N m)', read_only=True),
    ParameterSpec('torque.phases', DEFAULT_TORQUE['phases'],
                  'Phases (rad): amplitude cos(order angle + phase)', read_only=True),
    ParameterSpec('project', '',
                  'Project file or built-in project: engine, crankshaft, KDF, actuators, '
                  'driveline and load from it (then leave engine, design, load_side, '
                  'dyno_bandwidth and actuator.* unset); empty = those parameters',
                  read_only=True),
]


def resolved(values: dict) -> dict:
    """The declared ``values`` with the scenario file's profile and duration in place of
    their own; InputError for a torque whose orders, amplitudes and phases differ in
    number."""
    values = dict(values)
    for spec in PARAMETERS:
        if isinstance(spec.default, list):
            values[spec.name] = list(values[spec.name])  # ROS gives arrays of its own
    if values['scenario_file']:
        values.update(scenario_from_config(load_config(values['scenario_file'],
                                                       'scenario_file')))
    counts = {len(values[f'torque.{key}']) for key in ('orders', 'amplitudes', 'phases')}
    if len(counts) != 1:
        raise InputError('torque', 'orders, amplitudes and phases need the same number of entries')
    return values


STEPS_PER_PERIOD = 10  # integrator steps per period of the highest mode of a project's model
PROJECT_GIVES = ('engine', 'design', 'load_side', 'dyno_bandwidth', 'actuator.eccentricity_max',
                 'actuator.eccentricity_rate_limit', 'actuator.phase_rate_limit',
                 'actuator.time_constant')


def project_simulation(values: dict) -> Simulation:
    """The simulation of the ``project`` parameter's powertrain on the profile, with the
    ``device`` parameter's flywheel."""
    from kdf_sim.project.builtins import load_project
    defaults = {spec.name: spec.default for spec in PARAMETERS}
    for name in PROJECT_GIVES:
        if values[name] != defaults[name]:
            raise InputError(name, 'comes from the project parameter: leave it unset')
    project = load_project(values['project'])  # its errors name the file's fields
    design = project.design()
    if design is None and values['device'] == 'kdf':
        raise InputError('project', f'{project.name} has no kdf section for device kdf')
    k = project.project.kdf
    a = k.actuators if k is not None else None
    eccentricity, phase = actuators(design.eccentricity_max if design else 1e-3,
                                    a.eccentricity_rate_limit if a else 0.02,
                                    a.phase_rate_limit if a else 3.0,
                                    a.time_constant if a else 0.02)
    profile = Profile(values['profile.time'], values['profile.speed_rpm'], values['profile.load'])
    simulation = Simulation(project.engine(), values['device'], design, profile, eccentricity,
                            phase, values['step_size'], project.clutch(values['device']),
                            project.load_side, crankshaft=project.crankshaft())
    simulation.model.excitation_gain = values['engine_gain']
    # A crankshaft of several inertias has modes of kHz: the step resolves the highest
    # (STEPS_PER_PERIOD steps of its period; RK4 diverges beyond about 2.2).
    highest = float(max(linear_modes(simulation.model)[0], default=0.0))
    if highest > 0:
        simulation.step_size = min(simulation.step_size, 1.0 / (STEPS_PER_PERIOD * highest))
    return simulation


def build_simulation(values: dict) -> Simulation:
    """The simulation the parameter ``values`` (resolved) describe: the engine (a built-in
    one or harmonic), its KDF design (by name, else the engine's, else the default one)
    with the actuators' travel, the profile and the driveline; or the ``project``'s."""
    if values['project']:
        return project_simulation(values)
    if values['engine'] == 'harmonic':
        try:
            engine = HarmonicTorque(values['torque.mean'], list(zip(
                values['torque.orders'], values['torque.amplitudes'], values['torque.phases'],
                strict=True)))
        except InputError as error:  # named as the parameters: torque.orders[i], ...
            raise InputError(re.sub(r'^torque\.harmonics\[(\d+)\]\.(\w+)$', r'torque.\2s[\1]',
                                    error.field), error.message) from None
    else:
        engine = builtin_engine(values['engine'])
    design_name = values['design'] or (values['engine'] if values['engine'] in DESIGNS
                                       else DEFAULT_DESIGN)
    try:
        design = builtin_design(design_name)
    except InputError as error:
        raise error.within('engine', 'design') from None
    e_max = values['actuator.eccentricity_max'] or design.eccentricity_max
    try:
        design = design.with_parameters(eccentricity_max=e_max)
    except InputError as error:
        raise error.within('design.eccentricity_max', 'actuator.eccentricity_max') from None
    eccentricity, phase = actuators(e_max, values['actuator.eccentricity_rate_limit'],
                                    values['actuator.phase_rate_limit'],
                                    values['actuator.time_constant'])
    profile = Profile(values['profile.time'], values['profile.speed_rpm'], values['profile.load'])
    simulation = Simulation(engine, values['device'], design, profile, eccentricity, phase,
                            values['step_size'],
                            Driveline(dyno_bandwidth=values['dyno_bandwidth']),
                            values['load_side'])
    simulation.model.excitation_gain = values['engine_gain']
    return simulation
