"""Controller node: answers each engine-state sample (or every ``command_period`` of sim
time) with an actuator command for eccentricity and phase: zero (off), fixed values, or
looked up in the table over speed and load (``kdf_control.scheduling.lookup``), shaped by
saturation, dead band and rate limits (``kdf_control.supervision.shaping``). A watchdog ramps
the command to e = 0 (the mechanism then is a plain flywheel) while the engine state is stale
or invalid, and resumes when it returns. An optional adaptive trim
(``kdf_control.supervision.trim``, off by default) corrects the table's values from the live
order tracks of the crankshaft speed. The decisions are the ``Supervisor``'s
(``kdf_control.supervision.supervisor``); this node translates messages and parameters."""
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from kdf_control.supervision.decisions import NOTHING, Level
from kdf_control.supervision.parameters import PARAMETERS, parameter_lookup
from kdf_control.supervision.supervisor import WATCHDOG_PERIOD, Supervisor
from kdf_msgs.msg import ActuatorCommand, ActuatorState, EngineState, OrderTrack
from kdf_sim.ros.messages import ERROR, OK, WARN, diagnostic, stamp_ns
from kdf_sim.ros.parameters import declare, use_sim_time, watch
from kdf_sim.ros.spin import node_main

MODES = {'off': ActuatorCommand.MODE_OFF, 'fixed': ActuatorCommand.MODE_FIXED,
         'lookup': ActuatorCommand.MODE_LOOKUP, 'fallback': ActuatorCommand.MODE_FALLBACK}
LEVELS = {Level.OK: OK, Level.WARN: WARN, Level.ERROR: ERROR}


class ControlNode(Node):
    def __init__(self, **kwargs):
        super().__init__('kdf_control', **kwargs)
        use_sim_time(self)
        self.params = declare(self, PARAMETERS)
        self.supervisor = Supervisor(self.params, parameter_lookup(self.params), time.monotonic())
        watch(self, self.params, self.supervisor.refusal,
              lambda _, values: self.supervisor.configure(values))
        self.command_pub = self.create_publisher(ActuatorCommand, 'actuator_command', 100)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # A controller (re)started under a running mechanism takes over from where the actuators
        # stand: its first command waits for the first actuator_state while one is published.
        self.takeover = self.create_subscription(ActuatorState, 'actuator_state',
                                                 self._on_actuator_state, 1)
        # Deep enough for bursts at a 10 kHz sample rate (measured: a queue of 100 dropped 1 %).
        self.create_subscription(EngineState, 'engine_state', self._on_engine_state, 1000)
        self.create_subscription(OrderTrack, 'order_tracks', self._on_order_track, 100)
        self.create_timer(WATCHDOG_PERIOD, self._watchdog,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._check_clock()
        # Setting use_sim_time anew makes rclpy subscribe to /clock anew.
        self.add_post_set_parameters_callback(lambda _: self._check_clock())

    # What tests, the graph and kdf bench read of the controller.
    @property
    def shaper(self):
        return self.supervisor.shaper

    @property
    def received_inputs(self):
        return self.supervisor.received_inputs

    @property
    def rejected_inputs(self):
        return self.supervisor.rejected_inputs

    @property
    def rejected_tracks(self):
        return self.supervisor.rejected_tracks

    @property
    def held_inputs(self):
        return self.supervisor.held_inputs

    @property
    def commands_published(self):
        return self.supervisor.commands

    @property
    def taken_over(self):
        return self.supervisor.taken_over

    @property
    def last_input_ns(self):
        return self.supervisor.last_input_ns

    # Inputs.
    def _on_engine_state(self, msg):
        supervisor = self.supervisor
        # Asked only while the takeover waits: a graph query per sample would cost at 10 kHz.
        publisher = supervisor.takeover_pending and self.count_publishers('actuator_state') > 0
        self._carry_out(supervisor.on_engine_state(stamp_ns(msg.header.stamp), msg.speed, msg.load,
                                                   time.monotonic(), publisher), msg.header.stamp)

    def _on_actuator_state(self, msg):
        self._carry_out(self.supervisor.on_actuator_state(msg.eccentricity, msg.phase),
                        msg.header.stamp)

    def _on_order_track(self, msg):
        self._carry_out(self.supervisor.on_order_track(msg.signal, msg.speed, msg.orders,
                                                       msg.amplitudes, msg.phases),
                        msg.header.stamp)

    def _check_clock(self):
        """Puts the supervisor's check before rclpy's own /clock subscription (of sim time):
        rclpy raises on a time before 0, and the exception would end the node."""
        for subscription in self.subscriptions:
            take = subscription.callback
            if subscription.topic_name == '/clock' and not getattr(take, 'checked', False):
                subscription.callback = self._checked_clock(take)

    def _checked_clock(self, take):
        def on_clock(msg):
            decision = self.supervisor.on_clock(msg.clock.sec)
            if decision is NOTHING:
                take(msg)
            else:
                self._carry_out(decision, None)
        on_clock.checked = True
        return on_clock

    def _watchdog(self):
        now_ns, wall = self.get_clock().now().nanoseconds, time.monotonic()
        if self.takeover is not None and not self.supervisor.takeover_pending:
            # Done with it (not in its own callback): a 1-10 kHz stream the controller needs no
            # more.
            self.destroy_subscription(self.takeover)
            self.takeover = None
        self._carry_out(self.supervisor.on_tick(now_ns, wall), None)

    # Outputs.
    def _carry_out(self, decision, input_stamp):
        """Logs, publishes the command and reports of ``decision``; the command answers the
        input stamped ``input_stamp``, the reports carry its stamp (the clock's without one)."""
        for log in decision.logs:
            if log.warning:
                self.get_logger().warn(log.text)
            else:
                self.get_logger().info(log.text)
        if decision.command is not None:
            self._publish(decision.command, input_stamp)
        for report in decision.reports:
            stamp = input_stamp if input_stamp is not None else self.get_clock().now().to_msg()
            self.diagnostics_pub.publish(diagnostic(self, LEVELS[report.level], report.message,
                                                    report.values, stamp=stamp))

    def _publish(self, command, input_stamp):
        msg = ActuatorCommand(mode=MODES[command.mode], eccentricity=command.eccentricity,
                              phase=command.phase, eccentricity_target=command.eccentricity_target,
                              phase_target=command.phase_target,
                              eccentricity_trim=command.eccentricity_trim,
                              phase_trim=command.phase_trim)
        msg.header.stamp = self.get_clock().now().to_msg()
        if input_stamp is not None:
            msg.input_stamp = input_stamp
        self.command_pub.publish(msg)

    def log_counts(self):
        self.get_logger().info(f'{self.received_inputs} engine_state received, '
                               f'{self.rejected_inputs} rejected, '
                               f'{self.commands_published} commands published, '
                               f'{self.held_inputs} held for the actuators\' state')


def main(args=None):
    node_main(ControlNode, args)


if __name__ == '__main__':
    main()
