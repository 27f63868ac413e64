"""The controller's parameters as data (``PARAMETERS``, declared on the node by
``kdf_sim.ros.parameters.declare``), and what they configure: the lookup table, the command
shaper and the adaptive trim."""
import math

from kdf_control.scheduling.lookup import Lookup
from kdf_control.supervision.shaping import CommandShaper
from kdf_control.supervision.trim import Trim
from kdf_sim.common.parameters import ParameterSpec
from kdf_sim.models.designs import Design

MODES = ('off', 'fixed', 'lookup')  # the command sources a user chooses

PARAMETERS = [
    ParameterSpec('mode', 'off',
                  'Command source: off (e = 0), fixed (fixed.*) or lookup (the table)'),
    ParameterSpec('fixed.eccentricity', 0.0, 'Eccentricity in fixed mode (m)', 0.0, 1.0),
    ParameterSpec('fixed.phase', 0.0, 'Phase in fixed mode (rad)', -math.pi, math.pi),
    ParameterSpec('command_period', 0.0,
                  'Sim time between commands (s); 0 = answer every engine_state', 0.0, 10.0),
    ParameterSpec('limits.eccentricity_max', 0.003,
                  'Travel of the eccentricity actuator (m): commands saturate here', 1e-6, 1.0),
    ParameterSpec('limits.eccentricity_rate', 0.01,
                  'Largest rate of the commanded eccentricity (m/s)', 1e-9, 100.0),
    ParameterSpec('limits.phase_rate', 2.0,
                  'Largest rate of the commanded phase (rad/s)', 1e-9, 1000.0),
    ParameterSpec('dead_band.eccentricity', 2e-5,
                  'Changes of the target below this are not commanded (m)', 0.0, 0.01),
    ParameterSpec('dead_band.phase', 0.005,
                  'Changes of the target phase below this are not commanded (rad)', 0.0, 1.0),
    ParameterSpec('watchdog.timeout', 0.05,
                  'Sim time without a valid engine_state after which the command falls back to '
                  'e = 0 (s)', 1e-4, 60.0),
    ParameterSpec('watchdog.wall_timeout', 1.0,
                  'The same in wall time, for a sim or clock that stopped (s)', 0.01, 600.0),
    ParameterSpec('watchdog.fallback_rate', 0.02,
                  'Rate of the fall-back ramp to e = 0 (m/s)', 1e-9, 100.0),
    ParameterSpec('trim.inertia', 0.155,
                  "Inertia at the crankshaft of the trim's plant model (kg m^2)", 1e-6, 100.0),
    ParameterSpec('trim.gain', 0.3,
                  'Fraction of the measured residual corrected per order estimate', 1e-6, 1.0),
    ParameterSpec('trim.max_eccentricity', 0.0005, 'Authority of the trim on e (m)', 0.0, 0.1),
    ParameterSpec('trim.max_phase', 0.2, 'Authority of the trim on the phase (rad)', 0.0, math.pi),
    ParameterSpec('trim.enabled', False,
                  'Adaptive trim around the table from the order tracks (mode lookup; needs a '
                  'table file that records its design)'),
    ParameterSpec('trim.signal', 'joint_states/crankshaft/velocity',
                  'The order track the trim works on', read_only=True),
    ParameterSpec('table_file', '', 'Lookup table written by kdf table (YAML)', read_only=True),
    ParameterSpec('table.speed_rpm', [0.0], 'Table speed axis (rpm), increasing', read_only=True),
    ParameterSpec('table.load', [0.0], 'Table load axis (0..1), increasing', read_only=True),
    ParameterSpec('table.eccentricity', [0.0],
                  'Table eccentricity (m), row-major: one row per speed', read_only=True),
    ParameterSpec('table.phase', [0.0],
                  'Table phase (rad), row-major: one row per speed', read_only=True),
    ParameterSpec('table.eccentricity_max', 0.0, 'Table e_max (m)', read_only=True),
    ParameterSpec('table.phase_period', 2 * math.pi, 'Period of equivalent phases (rad)',
                  read_only=True),
]

# The shaper's argument for each parameter that configures it.
SHAPER_PARAMETERS = {'limits.eccentricity_max': 'eccentricity_max',
                     'limits.eccentricity_rate': 'eccentricity_rate',
                     'limits.phase_rate': 'phase_rate',
                     'dead_band.eccentricity': 'dead_band_eccentricity',
                     'dead_band.phase': 'dead_band_phase',
                     'watchdog.fallback_rate': 'fallback_rate'}


def parameter_lookup(values: dict) -> Lookup | None:
    """The lookup table the parameter ``values`` give (by name): the file ``table_file``, else
    the ``table.*`` arrays when they hold a table, else None."""
    if values['table_file']:
        return Lookup.from_file(values['table_file'])
    if len(values['table.speed_rpm']) > 1:
        return Lookup.from_flat(values['table.speed_rpm'], values['table.load'],
                                values['table.eccentricity'], values['table.phase'],
                                values['table.eccentricity_max'], values['table.phase_period'])
    return None


def command_shaper(values: dict, lookup: Lookup | None,
                   previous: CommandShaper | None = None) -> CommandShaper:
    """The shaper the parameter ``values`` configure, on the phase circle of ``lookup`` (a
    revolution without one); it goes on from the command of ``previous`` (its eccentricity
    within the new travel). InputError for a value it refuses."""
    shaper = CommandShaper(phase_period=lookup.phase_period if lookup else 2 * math.pi,
                           **{key: values[name] for name, key in SHAPER_PARAMETERS.items()})
    if previous is not None:
        shaper.eccentricity = min(previous.eccentricity, shaper.eccentricity_max)
        shaper.phase = previous.phase
    return shaper


def adaptive_trim(values: dict, design: Design | None,
                  previous: Trim | None = None) -> Trim | None:
    """The trim the parameter ``values`` configure for ``design``, None without one; it keeps
    the trims of ``previous`` (within the new authority) while it stays enabled in mode lookup,
    else starts from zero. InputError for a value it refuses."""
    if design is None:
        return None
    trim = Trim(design, values['trim.inertia'], values['trim.gain'],
                values['trim.max_eccentricity'], values['trim.max_phase'])
    if previous is not None and values['trim.enabled'] and values['mode'] == 'lookup':
        trim.eccentricity = min(max(previous.eccentricity, -trim.max_eccentricity),
                                trim.max_eccentricity)
        trim.phase = min(max(previous.phase, -trim.max_phase), trim.max_phase)
    return trim
