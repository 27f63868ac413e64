"""Controller node: answers each engine-state sample (or every ``command_period`` of sim
time) with an actuator command for eccentricity and phase: zero (off), fixed values, or
looked up in the table over speed and load (``kdf_control.lookup``)."""
import math

from diagnostic_msgs.msg import DiagnosticArray
from kdf_msgs.msg import ActuatorCommand, EngineState
from kdf_sim.profile import RPM
from kdf_sim.validation import InputError
from kdf_sim.rosutil import OK, WARN, descriptor, diagnostic, node_main, stamp_ns, use_sim_time
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from .lookup import Lookup

MODES = {'off': ActuatorCommand.MODE_OFF, 'fixed': ActuatorCommand.MODE_FIXED,
         'lookup': ActuatorCommand.MODE_LOOKUP}


class ControlNode(Node):
    def __init__(self, **kwargs):
        super().__init__('kdf_control', **kwargs)
        use_sim_time(self)
        self.mode = self.declare_parameter(
            'mode', 'off', descriptor('Command source: off (e = 0), fixed (fixed.eccentricity, fixed.phase) '
                                      'or lookup (the table in table_file)')).value
        table_file = self.declare_parameter(
            'table_file', '', descriptor('Lookup table written by kdf table (YAML); needed by mode lookup',
                                         read_only=True)).value
        self.lookup = Lookup.from_file(table_file) if table_file else None
        self.fixed_eccentricity = self.declare_parameter(
            'fixed.eccentricity', 0.0, descriptor('Eccentricity in fixed mode (m)', 0.0, 1.0)).value
        self.fixed_phase = self.declare_parameter(
            'fixed.phase', 0.0, descriptor('Phase in fixed mode (rad)', -math.pi, math.pi)).value
        self.command_period = self.declare_parameter(
            'command_period', 0.0,
            descriptor('Sim time between commands (s); 0 = answer every engine_state sample', 0.0, 10.0)).value
        if self.mode not in MODES:
            raise InputError('mode', f'{self.mode!r} is not one of {sorted(MODES)}')
        if self.mode == 'lookup' and self.lookup is None:
            raise InputError('mode', 'lookup needs a table: set table_file')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.last_command_ns = None
        self.rejected_inputs = 0
        self.command_pub = self.create_publisher(ActuatorCommand, 'actuator_command', 100)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(EngineState, 'engine_state', self._on_engine_state, 100)

    def _on_set_parameters(self, parameters):
        for parameter in parameters:
            if parameter.name == 'mode' and parameter.value not in MODES:
                return SetParametersResult(successful=False,
                                           reason=f'mode: {parameter.value!r} is not one of {sorted(MODES)}')
            if parameter.name == 'mode' and parameter.value == 'lookup' and self.lookup is None:
                return SetParametersResult(successful=False, reason='mode: lookup needs a table (table_file)')
        for parameter in parameters:
            if parameter.name == 'mode':
                self.mode = parameter.value
            elif parameter.name == 'fixed.eccentricity':
                self.fixed_eccentricity = parameter.value
            elif parameter.name == 'fixed.phase':
                self.fixed_phase = parameter.value
            elif parameter.name == 'command_period':
                self.command_period = parameter.value
        return SetParametersResult(successful=True)

    def _on_engine_state(self, msg):
        t_ns = stamp_ns(msg.header.stamp)
        if not all(math.isfinite(x) for x in (msg.speed, msg.load)):
            self.rejected_inputs += 1
            self.diagnostics_pub.publish(diagnostic(
                self, WARN, f'engine_state rejected: speed {msg.speed!r} rad/s, load {msg.load!r} must be finite',
                {'rejected_inputs': self.rejected_inputs}, stamp=msg.header.stamp))
            return
        if self.last_command_ns is not None and t_ns < self.last_command_ns:
            self.last_command_ns = None  # sim time jumped back: the sim restarted
        if self.last_command_ns is not None and t_ns - self.last_command_ns < self.command_period * 1e9:
            return
        self.last_command_ns = t_ns
        command = ActuatorCommand(mode=MODES[self.mode])
        if self.mode == 'fixed':
            command.eccentricity = command.eccentricity_target = self.fixed_eccentricity
            command.phase = command.phase_target = self.fixed_phase
        elif self.mode == 'lookup':
            e, phase = self.lookup.at(msg.speed / RPM, msg.load)
            command.eccentricity = command.eccentricity_target = e
            command.phase = command.phase_target = phase
        command.header.stamp = self.get_clock().now().to_msg()
        command.input_stamp = msg.header.stamp
        self.command_pub.publish(command)
        if t_ns % 1_000_000_000 < 1_000_000:
            self.diagnostics_pub.publish(diagnostic(self, OK, f'mode {self.mode}',
                                                    {'rejected_inputs': self.rejected_inputs},
                                                    stamp=msg.header.stamp))


def main(args=None):
    node_main(ControlNode, args)


if __name__ == '__main__':
    main()
