"""Controller node: answers each engine-state sample (or every ``command_period`` of sim
time) with an actuator command for eccentricity and phase: zero (off), fixed values, or
looked up in the table over speed and load (``kdf_control.lookup``), shaped by saturation,
dead band and rate limits (``kdf_control.shaping``). A watchdog ramps the command to e = 0
(the mechanism then is a plain flywheel) while the engine state is stale or invalid, and
resumes when it returns. An optional adaptive trim (``kdf_control.trim``, off by default)
corrects the table's values from the live order tracks of the crankshaft speed."""
import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from kdf_control.scheduling.lookup import Lookup
from kdf_control.supervision.shaping import CommandShaper
from kdf_control.supervision.trim import Trim
from kdf_msgs.msg import ActuatorCommand, ActuatorState, EngineState, OrderTrack
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.ros.messages import ERROR, OK, WARN, diagnostic, stamp_ns
from kdf_sim.ros.parameters import DOUBLE_ARRAY, descriptor, use_sim_time
from kdf_sim.ros.spin import node_main

MODES = {'off': ActuatorCommand.MODE_OFF, 'fixed': ActuatorCommand.MODE_FIXED,
         'lookup': ActuatorCommand.MODE_LOOKUP}
WATCHDOG_PERIOD = 0.01  # s of wall time between watchdog checks
TAKEOVER_WAIT = 2.0  # s of wall time the first command waits at most for the actuators' state
WALL_GRACE = 2 * WATCHDOG_PERIOD  # s of wall time without input before sim-time staleness counts
SHAPER_PARAMETERS = {'limits.eccentricity_max': 'eccentricity_max', 'limits.eccentricity_rate': 'eccentricity_rate',
                     'limits.phase_rate': 'phase_rate', 'dead_band.eccentricity': 'dead_band_eccentricity',
                     'dead_band.phase': 'dead_band_phase', 'watchdog.fallback_rate': 'fallback_rate'}


class ControlNode(Node):
    def __init__(self, **kwargs):
        super().__init__('kdf_control', **kwargs)
        use_sim_time(self)
        self.params = {}
        self._declare_parameters()
        self.lookup = self._load_table()
        if self.params['mode'] not in MODES:
            raise InputError('mode', f'{self.params["mode"]!r} is not one of {sorted(MODES)}')
        if self.params['mode'] == 'lookup' and self.lookup is None:
            raise InputError('mode', 'lookup needs a table: set table_file or the table.* parameters')
        self.design = self.lookup.design if self.lookup else None
        self.shaper = self._shaper(self.params)
        self.trim = self._trim(self.params)
        if self.params['trim.enabled'] and self.trim is None:
            raise InputError('trim.enabled', 'needs a table_file that records its design (kdf table writes one)')
        self.last_load = 0.0
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.last_input_ns = None  # sim stamp of the last valid engine state
        self.last_input_wall = None
        self.last_command_ns = None
        self.last_tick_ns = None
        self.last_tick_wall = time.monotonic()
        self.stale = False
        self.rejected_inputs = 0
        self.rejected_tracks = 0
        self.received_inputs = 0  # valid engine_state samples
        self.commands_published = 0
        self.command_pub = self.create_publisher(ActuatorCommand, 'actuator_command', 100)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # A controller (re)started under a running mechanism takes over from where the actuators
        # stand: its first command waits for the first actuator_state while one is published.
        self.takeover = self.create_subscription(ActuatorState, 'actuator_state', self._on_actuator_state, 1)
        self.taken_over = False
        self.first_input_wall = None
        self.held_inputs = 0  # engine states not answered while waiting for the actuators' state
        # Deep enough for bursts at a 10 kHz sample rate (measured: a queue of 100 dropped 1 %).
        self.create_subscription(EngineState, 'engine_state', self._on_engine_state, 1000)
        self.create_subscription(OrderTrack, 'order_tracks', self._on_order_track, 100)
        self.create_timer(WATCHDOG_PERIOD, self._watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))

    # Parameters.
    def _declare_parameters(self):
        specs = {
            'mode': ('off', 'Command source: off (e = 0), fixed (fixed.*) or lookup (the table)', None, None),
            'fixed.eccentricity': (0.0, 'Eccentricity in fixed mode (m)', 0.0, 1.0),
            'fixed.phase': (0.0, 'Phase in fixed mode (rad)', -math.pi, math.pi),
            'command_period': (0.0, 'Sim time between commands (s); 0 = answer every engine_state', 0.0, 10.0),
            'limits.eccentricity_max': (0.003, 'Travel of the eccentricity actuator (m): commands saturate here',
                                        1e-6, 1.0),
            'limits.eccentricity_rate': (0.01, 'Largest rate of the commanded eccentricity (m/s)', 1e-9, 100.0),
            'limits.phase_rate': (2.0, 'Largest rate of the commanded phase (rad/s)', 1e-9, 1000.0),
            'dead_band.eccentricity': (2e-5, 'Changes of the target below this are not commanded (m)', 0.0, 0.01),
            'dead_band.phase': (0.005, 'Changes of the target phase below this are not commanded (rad)', 0.0, 1.0),
            'watchdog.timeout': (0.05, 'Sim time without a valid engine_state after which the command falls '
                                       'back to e = 0 (s)', 1e-4, 60.0),
            'watchdog.wall_timeout': (1.0, 'The same in wall time, for a sim or clock that stopped (s)', 0.01, 600.0),
            'watchdog.fallback_rate': (0.02, 'Rate of the fall-back ramp to e = 0 (m/s)', 1e-9, 100.0),
            'trim.inertia': (0.155, 'Inertia at the crankshaft of the trim\'s plant model (kg m^2)', 1e-6, 100.0),
            'trim.gain': (0.3, 'Fraction of the measured residual corrected per order estimate', 1e-6, 1.0),
            'trim.max_eccentricity': (0.0005, 'Authority of the trim on e (m)', 0.0, 0.1),
            'trim.max_phase': (0.2, 'Authority of the trim on the phase (rad)', 0.0, math.pi),
        }
        for name, (default, text, low, high) in specs.items():
            self.params[name] = self.declare_parameter(name, default, descriptor(text, low, high)).value
        self.params['trim.enabled'] = self.declare_parameter(
            'trim.enabled', False, descriptor('Adaptive trim around the table from the order tracks (mode lookup; '
                                              'needs a table file that records its design)')).value
        self.params['trim.signal'] = self.declare_parameter(
            'trim.signal', 'joint_states/crankshaft/velocity',
            descriptor('The order track the trim works on', read_only=True)).value
        self.params['table_file'] = self.declare_parameter(
            'table_file', '', descriptor('Lookup table written by kdf table (YAML)', read_only=True)).value
        arrays = {
            'table.speed_rpm': 'Table speed axis (rpm), increasing',
            'table.load': 'Table load axis (0..1), increasing',
            'table.eccentricity': 'Table eccentricity (m), row-major: one row per speed',
            'table.phase': 'Table phase (rad), row-major: one row per speed',
        }
        for name, text in arrays.items():
            self.params[name] = list(self.declare_parameter(
                name, [0.0], descriptor(text, read_only=True, kind=DOUBLE_ARRAY)).value)
        for name, (default, text) in {'table.eccentricity_max': (0.0, 'Table e_max (m)'),
                                      'table.phase_period': (2 * math.pi, 'Period of equivalent phases (rad)')}.items():
            self.params[name] = self.declare_parameter(name, default, descriptor(text, read_only=True)).value

    def _load_table(self):
        p = self.params
        if p['table_file']:
            return Lookup.from_file(p['table_file'])
        if len(p['table.speed_rpm']) > 1:
            return Lookup.from_flat(p['table.speed_rpm'], p['table.load'], p['table.eccentricity'], p['table.phase'],
                                    p['table.eccentricity_max'], p['table.phase_period'])
        return None

    def _shaper(self, params):
        shaper = CommandShaper(phase_period=self.lookup.phase_period if self.lookup else 2 * math.pi,
                               **{key: params[name] for name, key in SHAPER_PARAMETERS.items()})
        old = getattr(self, 'shaper', None)
        if old is not None:
            shaper.eccentricity = min(old.eccentricity, shaper.eccentricity_max)
            shaper.phase = old.phase
        return shaper

    def _trim(self, params):
        if self.design is None:
            return None
        trim = Trim(self.design, params['trim.inertia'], params['trim.gain'], params['trim.max_eccentricity'],
                    params['trim.max_phase'])
        old = getattr(self, 'trim', None)
        if old is not None and params['trim.enabled'] and params['mode'] == 'lookup':
            trim.eccentricity = min(max(old.eccentricity, -trim.max_eccentricity), trim.max_eccentricity)
            trim.phase = min(max(old.phase, -trim.max_phase), trim.max_phase)
        return trim

    def _on_set_parameters(self, parameters):
        changed = dict(self.params)
        for parameter in parameters:
            changed[parameter.name] = parameter.value
        if changed['mode'] not in MODES:
            return SetParametersResult(successful=False,
                                       reason=f'mode: {changed["mode"]!r} is not one of {sorted(MODES)}')
        if changed['mode'] == 'lookup' and self.lookup is None:
            return SetParametersResult(successful=False, reason='mode: lookup needs a table (table_file or table.*)')
        if changed['trim.enabled'] and self.design is None:
            return SetParametersResult(successful=False, reason='trim.enabled: needs a table_file that records '
                                                                'its design')
        try:
            shaper = self._shaper(changed)
            trim = self._trim(changed)
        except InputError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self.params = changed
        self.shaper = shaper
        self.trim = trim  # a new trim starts from zero unless it stays enabled in lookup mode
        return SetParametersResult(successful=True)

    # Inputs and commands.
    def _on_engine_state(self, msg):
        t_ns = stamp_ns(msg.header.stamp)
        problem = None
        if not (math.isfinite(msg.speed) and math.isfinite(msg.load)):
            problem = f'engine_state rejected: speed {msg.speed!r} rad/s and load {msg.load!r} must be finite'
        elif not (0.0 <= msg.speed <= 20000 * RPM and -1e-9 <= msg.load <= 1.0 + 1e-9):
            problem = (f'engine_state rejected: speed {msg.speed:g} rad/s must be in [0, {20000 * RPM:.0f}] '
                       f'and load {msg.load:g} in [0, 1]')
        if problem:
            self.rejected_inputs += 1
            self._report(ERROR, problem, msg.header.stamp)
            return
        self.received_inputs += 1
        if self.last_input_ns is not None and t_ns < self.last_input_ns:
            self.last_command_ns = None  # sim time jumped back: the sim restarted
        self.last_input_ns = t_ns
        self.last_input_wall = time.monotonic()
        self.last_load = msg.load
        if self.stale:
            self.stale = False
            self._report(OK, f'engine_state back: mode {self.params["mode"]} resumed', msg.header.stamp)
        if self.last_command_ns is not None and t_ns - self.last_command_ns < self.params['command_period'] * 1e9:
            return
        if self._awaiting_actuators():
            self.held_inputs += 1
            return
        dt = (t_ns - self.last_command_ns) * 1e-9 if self.last_command_ns is not None else 0.0
        self.last_command_ns = t_ns
        mode = self.params['mode']
        trims = (0.0, 0.0)
        if mode == 'fixed':
            target = (self.params['fixed.eccentricity'], self.params['fixed.phase'])
        elif mode == 'lookup':
            target = self.lookup.at(msg.speed / RPM, msg.load)
            if self.params['trim.enabled']:
                trims = (self.trim.eccentricity, self.trim.phase)
                target = (target[0] + trims[0], target[1] + trims[1])
        else:
            target = (0.0, self.shaper.phase)
        e, phase = self.shaper.update(dt, *target)
        self._publish(MODES[mode], e, phase, target, msg.header.stamp, trims)
        if t_ns % 1_000_000_000 < max(1, round(dt * 1e9)):
            self._report(OK, f'mode {mode}', msg.header.stamp)

    def _on_actuator_state(self, msg):
        if self.taken_over:
            return
        e, phase = msg.eccentricity, msg.phase
        if not (math.isfinite(e) and math.isfinite(phase) and 0.0 <= e <= 1.0 and abs(phase) <= math.pi + 1e-9):
            self._report(WARN, f'actuator_state rejected: eccentricity {e!r} m must be in [0, 1] and phase {phase!r} '
                               f'rad in [-pi, pi]; not taken over', msg.header.stamp)
            return
        if not self.commands_published:
            self.shaper.take_over(e, phase)
            self.get_logger().info(f'took over the actuators at e = {e:g} m, phase {phase:g} rad '
                                   f'({self.held_inputs} engine states held for it)')
        self.taken_over = True

    def _awaiting_actuators(self):
        """True while the first command waits for the actuators' state: a publisher of it is
        known, none has arrived (its subscription can match ~0.1 s after engine_state's), for
        at most TAKEOVER_WAIT of wall time."""
        if self.taken_over or self.commands_published:
            return False
        if self.first_input_wall is None:
            self.first_input_wall = time.monotonic()
        if not self.count_publishers('actuator_state'):
            return False  # no sim or rig reports them (a replayed bag): start from e = 0
        if time.monotonic() - self.first_input_wall > TAKEOVER_WAIT:
            self.get_logger().warn(f'no actuator_state within {TAKEOVER_WAIT:g} s: starting from e = 0')
            return False
        return True

    def _on_order_track(self, msg):
        """A trim step per order estimate of the crankshaft speed at the main order."""
        if not (self.params['trim.enabled'] and self.params['mode'] == 'lookup') or self.stale:
            return
        if msg.signal != self.params['trim.signal']:
            return
        k = self.trim.order
        index = next((i for i, order in enumerate(msg.orders) if abs(order - k) < 1e-9), None)
        problem = None
        if not len(msg.orders) == len(msg.amplitudes) == len(msg.phases):
            problem = (f'order_tracks rejected: {len(msg.orders)} orders, {len(msg.amplitudes)} amplitudes and '
                       f'{len(msg.phases)} phases')
        elif not (math.isfinite(msg.speed) and msg.speed > 0):
            problem = f'order_tracks rejected: speed {msg.speed!r} rad/s must be finite and positive'
        elif index is not None and not (math.isfinite(msg.amplitudes[index]) and math.isfinite(msg.phases[index])):
            problem = f'order_tracks rejected: order {k:g} with amplitude {msg.amplitudes[index]!r} and phase ' \
                      f'{msg.phases[index]!r}'
        if problem:
            self.rejected_tracks += 1
            self._report(WARN, problem, msg.header.stamp)
            return
        if index is None:
            return
        table = self.lookup.at(msg.speed / RPM, self.last_load)
        self.trim.update(msg.speed, msg.amplitudes[index], msg.phases[index], *table)

    def _watchdog(self):
        """Falls back to e = 0 while the engine state is stale (in sim time, or in wall time
        when the clock has stopped too); the ramp advances with sim time, else wall time."""
        now_ns = self.get_clock().now().nanoseconds
        wall = time.monotonic()
        if self.takeover is not None and (self.taken_over or self.commands_published):
            # Done with it (not in its own callback): a 1-10 kHz stream the controller needs no more.
            self.destroy_subscription(self.takeover)
            self.takeover = None
        sim_dt = (now_ns - self.last_tick_ns) * 1e-9 if self.last_tick_ns is not None else 0.0
        wall_dt = wall - self.last_tick_wall
        self.last_tick_ns, self.last_tick_wall = now_ns, wall
        if self.last_input_ns is None:
            return  # nothing to answer yet
        # Stale in sim time only if no input arrived for a while in wall time too: a controller
        # that is behind sees /clock run ahead of the inputs still queued for it.
        quiet = wall - self.last_input_wall
        stale_sim = now_ns - self.last_input_ns > self.params['watchdog.timeout'] * 1e9 and quiet > WALL_GRACE
        stale_wall = quiet > self.params['watchdog.wall_timeout']
        if not (stale_sim or stale_wall):
            return
        if not self.stale:
            self.stale = True
            self.last_command_ns = None
            self._report(WARN, 'engine_state stale: falling back to e = 0', None)
        e, phase = self.shaper.fall_back(sim_dt if sim_dt > 0 else wall_dt)
        self._publish(ActuatorCommand.MODE_FALLBACK, e, phase, (0.0, phase), None)

    def _publish(self, mode, e, phase, target, input_stamp, trims=(0.0, 0.0)):
        command = ActuatorCommand(mode=mode, eccentricity=e, phase=phase, eccentricity_target=float(target[0]),
                                  phase_target=float(target[1]), eccentricity_trim=float(trims[0]),
                                  phase_trim=float(trims[1]))
        command.header.stamp = self.get_clock().now().to_msg()
        if input_stamp is not None:
            command.input_stamp = input_stamp
        self.command_pub.publish(command)
        self.commands_published += 1

    def log_counts(self):
        self.get_logger().info(f'{self.received_inputs} engine_state received, {self.rejected_inputs} rejected, '
                               f'{self.commands_published} commands published, {self.held_inputs} held for the '
                               f'actuators\' state')

    def _report(self, level, message, stamp):
        self.diagnostics_pub.publish(diagnostic(
            self, level, message, {'mode': self.params['mode'], 'stale': self.stale,
                                   'rejected_inputs': self.rejected_inputs,
                                   'eccentricity_m': f'{self.shaper.eccentricity:.6g}',
                                   'phase_rad': f'{self.shaper.phase:.6g}'},
            stamp=stamp if stamp is not None else self.get_clock().now().to_msg()))


def main(args=None):
    node_main(ControlNode, args)


if __name__ == '__main__':
    main()
