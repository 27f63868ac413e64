"""Simulation node: the time authority of the kdf graph.

Steps a drivetrain model (``kdf_sim.dynamics.simulation``) in lockstep with fixed sub-steps,
and after each publish period publishes ``/clock`` and the samples of that instant, all
stamped with the same sim time. Runs as fast as possible (``real_time_factor`` 0) or paced on
the wall clock. Its decisions (pacing, the check of commands, the loop latency, the start)
are the plain classes of ``kdf_sim.runtime``; the node translates messages and parameters."""
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from kdf_msgs.msg import ActuatorCommand, ActuatorState, DrivetrainTorques, EngineState
from kdf_sim.ros.messages import OK, WARN, diagnostic, stamp_ns, time_msg
from kdf_sim.ros.parameters import declare, watch
from kdf_sim.ros.spin import node_main
from kdf_sim.runtime.command_check import ActuatorStatus, CommandCheck
from kdf_sim.runtime.control_rate import control_every, samples_with_control
from kdf_sim.runtime.latency import LatencyRing
from kdf_sim.runtime.pacing import Pacer
from kdf_sim.runtime.parameters import PARAMETERS, build_simulation, resolved
from kdf_sim.runtime.start_gate import StartGate

STATUS = {ActuatorStatus.TRACKING: ActuatorState.STATUS_TRACKING,
          ActuatorStatus.RATE_LIMITED: ActuatorState.STATUS_RATE_LIMITED,
          ActuatorStatus.AT_LIMIT: ActuatorState.STATUS_AT_LIMIT,
          ActuatorStatus.REJECTED: ActuatorState.STATUS_REJECTED}


class SimNode(Node):
    def __init__(self, defaults=None, **kwargs):
        """``defaults`` replaces the built-in default of any parameter (by name); values
        given on the command line or in a parameter file still win."""
        super().__init__('kdf_sim', **kwargs)
        self.finished = False
        self.params = resolved(declare(self, PARAMETERS, defaults))
        p = self.params
        self.control_every = control_every(p['publish_rate'], p['control_rate'])
        self.simulation = build_simulation(p)
        self.eccentricity, self.phase = self.simulation.eccentricity, self.simulation.phase
        self.period_ns = round(1e9 / p['publish_rate'])
        self.substeps = max(1, math.ceil(self.period_ns * 1e-9 / p['step_size'] - 1e-9))
        self.duration = p['duration']
        self.diagnostics_period_ns = round(p['diagnostics_period'] * 1e9)
        self.gate = StartGate(int(p['wait_subscribers']))
        self.steps = 0
        self.published = 0  # samples published on joint_states and drivetrain_torques
        self.commands_received = 0
        self.commands = CommandCheck(self.eccentricity, self.phase)
        # From a sample with the operating point leaving to the command answering it.
        self.latency = LatencyRing(self.period_ns * self.control_every)
        self.first_publish_wall = self.last_publish_wall = None

        clock_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', clock_qos)
        self.joint_pub = self.create_publisher(JointState, 'joint_states', 100)
        self.engine_pub = self.create_publisher(EngineState, 'engine_state', 100)
        self.torque_pub = self.create_publisher(DrivetrainTorques, 'drivetrain_torques', 100)
        self.actuator_pub = self.create_publisher(ActuatorState, 'actuator_state', 100)
        # The messages are made once and refilled: publish serialises them at once, and
        # constructing them (each with its header and stamps) took a fifth of the graph's time.
        self._messages = (ClockMsg(), JointState(), EngineState(), DrivetrainTorques(),
                          ActuatorState())
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(ActuatorCommand, 'actuator_command', self._on_command, 100)

        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.pacer = Pacer(self.period_ns * 1e-9, p['real_time_factor'], time.monotonic())
        self.timer = self.create_timer(self.pacer.timer_period, self._on_timer, clock=self.wall)
        self.started = False
        watch(self, self.params, apply=self._apply_parameters)

    def _apply_parameters(self, names, values):
        if 'real_time_factor' in names:
            self.pacer.set_factor(values['real_time_factor'], time.monotonic(), self.steps)
            self.timer.cancel()
            self.timer = self.create_timer(self.pacer.timer_period, self._on_timer,
                                           clock=self.wall)

    def _on_timer(self):
        if not self.started:
            if self.gate.open or self.gate.update(self._fewest_subscribers(), time.monotonic()):
                self._start()
            return
        for _ in range(self.pacer.due(time.monotonic(), self.steps)):
            if self.duration and self.steps * self.period_ns >= self.duration * 1e9:
                self._finish()
                return
            self._advance()

    def _fewest_subscribers(self):
        return min(self.joint_pub.get_subscription_count(),
                   self.engine_pub.get_subscription_count())

    def _start(self):
        # The initial state goes out from the executor, once the graph's subscriptions exist.
        self.started = True
        self.pacer.restart(time.monotonic(), self.steps)
        self._publish(0)
        self._report(OK, 'running')

    def _advance(self):
        self.simulation.advance(self.period_ns * 1e-9)
        self.steps += 1
        t_ns = self.steps * self.period_ns
        self._publish(t_ns)
        if t_ns % self.diagnostics_period_ns < self.period_ns:
            rejected = self.commands.rejected
            self._report(WARN if rejected else OK,
                         self.commands.last_rejection if rejected else 'running')

    def _publish(self, t_ns):
        clock, joints, engine, torques, state = self._messages
        control = self.steps % self.control_every == 0
        sec, nanosec = divmod(t_ns, 1_000_000_000)
        for msg in (joints, engine, torques, state):
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        clock.clock.sec, clock.clock.nanosec = sec, nanosec
        s = self.simulation.sample()
        if control:
            self.clock_pub.publish(clock)
        joints.name = list(s.joint_names)
        joints.position = list(s.joint_positions)
        joints.velocity = list(s.joint_velocities)
        joints.effort = list(s.joint_efforts)
        self.joint_pub.publish(joints)
        torques.engine_torque, torques.compensation_torque = s.engine_torque, s.compensation_torque
        torques.clutch_torque, torques.load_torque = s.clutch_torque, s.load_torque
        torques.rod_force, torques.torque_sensor_torque = s.rod_force, s.torque_sensor_torque
        self.torque_pub.publish(torques)
        if control:
            # The actuators' state before the engine state the controller answers: a controller
            # that starts takes over from it.
            self._fill_actuator_state(state)
            self.actuator_pub.publish(state)
            engine.crank_angle, engine.speed, engine.load = s.crank_angle, s.speed, s.load
            engine.engine_torque, engine.mean_torque = s.engine_torque, s.mean_torque
            self.engine_pub.publish(engine)
        now = time.perf_counter()
        if control:
            self.latency.sent(t_ns, now)
        if not self.published:
            self.first_publish_wall = now
        self.last_publish_wall = now
        self.published += 1

    def _fill_actuator_state(self, state):
        e, b = self.eccentricity, self.phase
        state.status = STATUS[self.commands.status()]
        state.eccentricity, state.phase = e.position, b.position
        state.eccentricity_rate, state.phase_rate = e.rate, b.rate
        state.eccentricity_command, state.phase_command = e.command, b.command

    def _on_command(self, msg):
        self.commands_received += 1
        self.latency.answer(stamp_ns(msg.input_stamp), time.perf_counter())
        problem = self.commands.receive(msg.eccentricity, msg.phase)
        if problem:
            self._report(WARN, problem)

    def _report(self, level, message):
        self.diagnostics_pub.publish(diagnostic(
            self, level, message, {
                'sim_time_s': f'{self.steps * self.period_ns * 1e-9:.6f}',
                'steps': self.steps, 'rejected_commands': self.rejected_commands,
                'publish_rate_hz': f'{1e9 / self.period_ns:g}', 'substeps': self.substeps,
                'real_time_factor': self.pacer.real_time_factor},
            stamp=time_msg(self.steps * self.period_ns)))

    @property
    def rejected_commands(self):
        """Commands rejected (not finite, or outside the actuators' ranges)."""
        return self.commands.rejected_commands

    @property
    def answered(self):
        """Samples answered by a command that names them."""
        return self.latency.answered

    @property
    def controls(self):
        """Samples published with the operating point (engine_state, actuator_state, /clock):
        those of sample index 0, n, 2n ... with n = control_every."""
        return samples_with_control(self.published, self.control_every)

    def latencies(self, skip_s=0.5):
        """The loop latencies kept (s), oldest first, without those of the first ``skip_s`` s
        of samples if they are still kept."""
        return self.latency.latencies(skip_s)

    def log_counts(self):
        tail = self.latencies()
        if tail.size:
            latency = (f'loop latency median {1e3 * np.median(tail):.3f} ms, '
                       f'p99 {1e3 * np.percentile(tail, 99):.3f} ms after the first 0.5 s')
        else:
            latency = 'no loop latency (no command answered a sample)'
        pace = ''
        if self.published > 1:
            stepped = (self.published - 1) * self.period_ns * 1e-9
            pace = (f', stepping real-time factor '
                    f'{stepped / (self.last_publish_wall - self.first_publish_wall):.3f}')
        self.get_logger().info(
            f'{self.published} samples published ({self.controls} with the operating point), '
            f'{self.commands_received} commands received '
            f'({self.answered} answering a sample), {self.rejected_commands} rejected; '
            f'{latency}{pace}')

    def _finish(self):
        if not self.finished:
            self.finished = True
            self.timer.cancel()
            self._report(OK, f'finished at {self.steps * self.period_ns * 1e-9:g} s of sim time')


def main(args=None):
    node_main(SimNode, args)


if __name__ == '__main__':
    main()
