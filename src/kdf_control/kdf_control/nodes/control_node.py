"""Controller node: answers each engine-state sample (or every ``command_period`` of sim
time) with an actuator command for eccentricity and phase: zero (off), fixed values, or
looked up in the table over speed and load (``kdf_control.scheduling.lookup``), shaped by
saturation, dead band and rate limits (``kdf_control.supervision.shaping``). A watchdog ramps
the command to e = 0 (the mechanism then is a plain flywheel) while the engine state is stale
or invalid, and resumes when it returns. An optional adaptive trim
(``kdf_control.supervision.trim``, off by default) corrects the table's values from the live
order tracks of the crankshaft speed. The decisions are the ``Supervisor``'s
(``kdf_control.supervision.supervisor``); this node translates messages and parameters.

At the rig's edge (``kdf_control.runtime.edge``) the speed and load may come from standard
messages (a JointState joint's velocity, Float64 topics) and the commands go to a ros2_control
forward command controller as well as, or instead of, kdf's ActuatorCommand."""
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from kdf_control.runtime import edge
from kdf_control.supervision.decisions import NOTHING, Decision, Level
from kdf_control.supervision.parameters import PARAMETERS, parameter_lookup
from kdf_control.supervision.supervisor import WATCHDOG_PERIOD, Supervisor
from kdf_msgs.msg import ActuatorCommand, ActuatorState, EngineState, OrderTrack
from kdf_sim.ros.messages import ERROR, OK, WARN, diagnostic, stamp_ns
from kdf_sim.ros.parameters import declare, use_sim_time, watch
from kdf_sim.ros.spin import node_main

MODES = {'off': ActuatorCommand.MODE_OFF, 'fixed': ActuatorCommand.MODE_FIXED,
         'lookup': ActuatorCommand.MODE_LOOKUP, 'fallback': ActuatorCommand.MODE_FALLBACK}
LEVELS = {Level.OK: OK, Level.WARN: WARN, Level.ERROR: ERROR}
NO_STAMP = Time()  # the input stamp of a command that answers no input
TYPE_CHECK_TICKS = 100  # watchdog ticks (1 s) between looks at the types offered on its topics


def type_problems(node, reported, taken=None):
    """Lines for the topics ``node`` takes (``taken``: topic -> type; default: those of its
    subscriptions) whose publishers offer another type (a remap to a topic of another type:
    nothing arrives, and ROS says nothing); each line once, ``reported`` keeps those said."""
    if taken is None:
        taken = {s.topic_name: edge.type_name(s.msg_type.__module__, s.msg_type.__name__)
                 for s in node.subscriptions}
    offered = {topic: [info.topic_type for info in node.get_publishers_info_by_topic(topic)]
               for topic in taken}
    lines = [line for line in edge.type_mismatches(taken, offered) if line not in reported]
    reported.update(lines)
    return lines


class ControlNode(Node):
    def __init__(self, **kwargs):
        super().__init__('kdf_control', **kwargs)
        # Sim time unless the user says otherwise: a rig without /clock runs on its own time.
        if 'use_sim_time' not in self._parameter_overrides:
            use_sim_time(self)
        self.params = declare(self, PARAMETERS + edge.PARAMETERS)
        config = edge.edge_config(self.params)
        self.edge = edge.EdgeInputs(config)
        # kdf's own engine_state carries speed and load: the supervisor checks it as it comes.
        self.direct = config.speed_source == config.load_source == edge.ENGINE_STATE
        self.supervisor = Supervisor(self.params, parameter_lookup(self.params), time.monotonic())
        watch(self, self.params, self.supervisor.refusal,
              lambda _, values: self.supervisor.configure(values))
        self.command_pub = (self.create_publisher(ActuatorCommand, 'actuator_command', 100)
                            if config.actuator_command else None)
        self.forward_pub = (self.create_publisher(Float64MultiArray, config.commands_topic, 100)
                            if config.controller else None)
        # One message of each, filled anew per command (rclpy serialises it at publish): a new
        # message per command cost a third of the callback at 1-10 kHz.
        self.command_msg, self.forward_msg = ActuatorCommand(), Float64MultiArray()
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # A controller (re)started under a running mechanism takes over from where the actuators
        # stand: its first command waits for the first actuator_state while one is published.
        self.takeover = self.create_subscription(ActuatorState, 'actuator_state',
                                                 self._on_actuator_state, 1)
        self._subscribe_inputs(config)
        self.create_subscription(OrderTrack, 'order_tracks', self._on_order_track, 100)
        self.type_reports, self.ticks = set(), 0
        self.create_timer(WATCHDOG_PERIOD, self._watchdog,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._check_clock()
        # Setting use_sim_time anew makes rclpy subscribe to /clock anew.
        self.add_post_set_parameters_callback(lambda _: self._check_clock())

    def _subscribe_inputs(self, config):
        """The subscriptions of the chosen sources of speed and load (``self.inputs``: their
        resolved topics by source)."""
        # Deep enough for bursts at a 10 kHz sample rate (measured: a queue of 100 dropped 1 %).
        wanted = []
        if config.takes_engine_state:
            wanted.append((EngineState, edge.ENGINE_STATE, self._on_engine_state, 1000))
        if config.speed_source == 'joint_state':
            wanted.append((JointState, edge.JOINT_STATES, self._on_joint_state, 1000))
        elif config.speed_source == 'float64':
            wanted.append((Float64, edge.SPEED, self._on_speed, 1000))
        if config.load_source == 'float64':
            wanted.append((Float64, edge.LOAD, self._on_load, 100))
        self.inputs = {}
        for kind, topic, callback, depth in wanted:
            self.inputs[topic] = self.create_subscription(kind, topic, callback,
                                                          depth).topic_name

    # What tests, the graph and kdf bench read of the controller.
    @property
    def shaper(self):
        return self.supervisor.shaper

    @property
    def received_inputs(self):
        return self.supervisor.received_inputs

    @property
    def rejected_inputs(self):
        return self.supervisor.rejected_inputs + self.edge.rejected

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
        if self.direct:
            self._answer(stamp_ns(msg.header.stamp), msg.speed, msg.load, msg.header.stamp)
        else:
            self._take(self.edge.on_engine_state(stamp_ns(msg.header.stamp), msg.speed, msg.load,
                                                 self.inputs[edge.ENGINE_STATE]),
                       msg.header.stamp)

    def _on_joint_state(self, msg):
        if self.supervisor.takeover_pending:  # a joint state broadcaster's actuator joints
            found = self.edge.actuator_positions(msg.name, msg.position)
            if found is not None:
                self._carry_out(self.supervisor.on_actuator_state(*found), msg.header.stamp)
        self._take(self.edge.on_joint_state(stamp_ns(msg.header.stamp), msg.name, msg.velocity,
                                            self.inputs[edge.JOINT_STATES]), msg.header.stamp)

    def _on_speed(self, msg):
        # A Float64 has no stamp: the sample is the node's time of arrival.
        now = self.get_clock().now()
        self._take(self.edge.on_speed(now.nanoseconds, msg.data, self.inputs[edge.SPEED]),
                   now.to_msg())

    def _on_load(self, msg):
        self._take(self.edge.take_load(msg.data, self.get_clock().now().nanoseconds,
                                       self.inputs[edge.LOAD]), None)

    def _take(self, answer, stamp):
        """Answers an operating point of the edge, or reports why an input was rejected."""
        if isinstance(answer, edge.Sample):
            self._answer(answer.t_ns, answer.speed, answer.load, stamp)
        elif isinstance(answer, edge.Problem):
            if answer.first:
                self.get_logger().warn(answer.text)
            if answer.due:
                self._carry_out(Decision(reports=(self.supervisor._report(Level.ERROR,
                                                                          answer.text),)), stamp)

    def _answer(self, t_ns, speed, load, stamp):
        supervisor = self.supervisor
        # Asked only while the takeover waits: a graph query per sample would cost at 10 kHz.
        publisher = supervisor.takeover_pending and self.count_publishers('actuator_state') > 0
        self._carry_out(supervisor.on_engine_state(t_ns, speed, load, time.monotonic(),
                                                   publisher), stamp)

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
        self.ticks += 1
        if self.ticks % TYPE_CHECK_TICKS == 0:
            for line in type_problems(self, self.type_reports):
                self.get_logger().warn(line)
                self.diagnostics_pub.publish(diagnostic(
                    self, WARN, line, stamp=self.get_clock().now().to_msg()))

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
        msg = self.command_msg
        msg.mode = MODES[command.mode]
        msg.eccentricity, msg.phase = command.eccentricity, command.phase
        msg.eccentricity_target, msg.phase_target = (command.eccentricity_target,
                                                     command.phase_target)
        msg.eccentricity_trim, msg.phase_trim = command.eccentricity_trim, command.phase_trim
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(
            self.get_clock().now().nanoseconds, 1_000_000_000)
        msg.input_stamp = input_stamp if input_stamp is not None else NO_STAMP
        if self.command_pub is not None:
            self.command_pub.publish(msg)
        if self.forward_pub is not None:
            self.forward_msg.data = edge.command_data(self.edge.config, command.eccentricity,
                                                      command.phase)
            self.forward_pub.publish(self.forward_msg)

    def log_counts(self):
        self.get_logger().info(f'{self.received_inputs} engine_state received, '
                               f'{self.rejected_inputs} rejected, '
                               f'{self.commands_published} commands published, '
                               f'{self.held_inputs} held for the actuators\' state')


def main(args=None):
    node_main(ControlNode, args)


if __name__ == '__main__':
    main()
