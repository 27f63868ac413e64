"""Simulation node: the time authority of the kdf graph.

Steps a drivetrain model (``kdf_sim.dynamics.simulation``) in lockstep with fixed sub-steps,
a chunk of samples up to the next one with the operating point in one compiled call, and
publishes ``/clock`` and the samples of each instant, all stamped with the same sim time (the
per-sample topics with every n-th sample), and the samples of every channel in blocks. Runs
as fast as possible (``real_time_factor`` 0) or paced on the wall clock. Its decisions
(pacing, the chunks and blocks, the check of commands, the loop latency, the start) are the
plain classes of ``kdf_sim.runtime``; the node translates messages and parameters."""
import math
import time
from array import array

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from kdf_msgs.msg import (
    ActuatorCommand,
    ActuatorState,
    DrivetrainTorques,
    EngineState,
    SampleBlock,
)
from kdf_sim.ros.messages import OK, WARN, diagnostic, stamp_ns, time_msg
from kdf_sim.ros.parameters import declare, watch
from kdf_sim.ros.spin import node_main
from kdf_sim.runtime.blocks import BlockAssembler, Schedule, block_size, last_sample
from kdf_sim.runtime.command_check import ActuatorStatus, CommandCheck
from kdf_sim.runtime.control_rate import control_every, every_nth, samples_with_control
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
        rate = p['publish_rate']
        self.control_every = control_every(rate, p['control_rate'])
        self.simulation = build_simulation(p)
        self.eccentricity, self.phase = self.simulation.eccentricity, self.simulation.phase
        self.period_ns = round(1e9 / rate)
        self.substeps = max(1, math.ceil(self.period_ns * 1e-9 / p['step_size'] - 1e-9))
        self.duration = p['duration']
        self.schedule = Schedule(self.control_every,
                                 every_nth(rate, p['joint_states_rate'], 'joint_states_rate'),
                                 last_sample(self.duration, self.period_ns) if self.duration
                                 else None)
        channels = self.simulation.channels
        self.blocks = (BlockAssembler(len(channels), block_size(rate, p['block_rate']))
                       if p['block_rate'] else None)
        self.diagnostics_period_ns = round(p['diagnostics_period'] * 1e9)
        self.gate = StartGate(int(p['wait_subscribers']))
        self.steps = 0  # the index of the last sample made
        self.chunks = 0  # chunks stepped: each ends on a sample with the operating point
        self.published = 0  # samples made and published (on the per-sample topics or blocks)
        self.on_topics = 0  # samples published on joint_states and drivetrain_torques
        self.blocks_published = 0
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
        self.block_pub = (self.create_publisher(SampleBlock, 'sample_blocks', 100)
                          if self.blocks else None)
        # The messages are made once and refilled: publish serialises them at once, and
        # constructing them (each with its header and stamps) took a fifth of the graph's time.
        self._messages = (ClockMsg(), JointState(name=list(self.simulation.joint_names)),
                          EngineState(), DrivetrainTorques(torque_sensor_torque=math.nan),
                          ActuatorState())
        self._block = SampleBlock(sample_period=self.period_ns * 1e-9,
                                  channels=[name for name, _ in channels],
                                  units=[unit for _, unit in channels])
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # Deep: a sim catching up (many chunks in one callback) must not drop the commands
        # answering them (with 100, a 10-minute soak at 10 kHz on a loaded machine lost 9 %).
        self.create_subscription(ActuatorCommand, 'actuator_command', self._on_command, 1000)

        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        # Paced a chunk at a time: its samples are due when its last one is.
        self.pacer = Pacer(self.period_ns * self.control_every * 1e-9, p['real_time_factor'],
                           time.monotonic())
        self.timer = self.create_timer(self.pacer.timer_period, self._on_timer, clock=self.wall)
        self.started = False
        watch(self, self.params, apply=self._apply_parameters)

    def _apply_parameters(self, names, values):
        if 'real_time_factor' in names:
            self.pacer.set_factor(values['real_time_factor'], time.monotonic(), self.chunks)
            self.timer.cancel()
            self.timer = self.create_timer(self.pacer.timer_period, self._on_timer,
                                           clock=self.wall)

    def _on_timer(self):
        if not self.started:
            if self.gate.open or self.gate.update(self._fewest_subscribers(), time.monotonic()):
                self._start()
            return
        for _ in range(self.pacer.due(time.monotonic(), self.chunks)):
            count = self.schedule.chunk(self.steps)
            if not count:
                self._finish()
                return
            self._advance(count)

    def _fewest_subscribers(self):
        """Of the operating point and of the samples (per sample or in blocks)."""
        samples = self.joint_pub.get_subscription_count()
        if self.block_pub is not None:
            samples += self.block_pub.get_subscription_count()
        return min(samples, self.engine_pub.get_subscription_count())

    def _start(self):
        # The initial state goes out from the executor, once the graph's subscriptions exist.
        self.started = True
        self.pacer.restart(time.monotonic(), self.chunks)
        self._publish(0, self.simulation.state_channels())
        self._report(OK, 'running')

    def _advance(self, count):
        first = self.steps + 1
        self._publish(first, self.simulation.advance(self.period_ns * 1e-9, count))
        self.steps += count
        self.chunks += 1
        period = self.diagnostics_period_ns  # a status when the chunk passed a multiple of it
        if self.steps * self.period_ns // period > (first - 1) * self.period_ns // period:
            rejected = self.commands.rejected
            self._report(WARN if rejected else OK,
                         self.commands.last_rejection if rejected else 'running')

    def _publish(self, first, channels):
        """Publishes the samples ``first``, ``first + 1`` ... (a column of ``channels`` each):
        the per-sample topics with every n-th of them, the operating point with the last if it
        carries it (after ``/clock`` and before its own samples, as one sample at a time),
        then the blocks they complete."""
        count = channels.shape[1]
        last = first + count - 1
        control = self.schedule.with_control(last)
        columns = self.schedule.per_sample(first, count)
        for i in columns:
            if i < count - 1 or not control:
                self._publish_sample(first + i, channels[:, i])
        if control:
            self._publish_control(last, channels[:, -1], count - 1 in columns)
        now = time.perf_counter()
        if control:
            self.latency.sent(last * self.period_ns, now)
        if self.blocks is not None:
            for index, block in self.blocks.add(channels, first):
                self._publish_block(index, block)
        if not self.published:
            self.first_publish_wall = now
        self.last_publish_wall = now
        self.published += count

    def _publish_sample(self, index, column):
        _, joints, _, torques, _ = self._messages
        sec, nanosec = divmod(index * self.period_ns, 1_000_000_000)
        for msg in (joints, torques):
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        j = len(joints.name)
        values = column.tolist()
        joints.position, joints.velocity = values[:j], values[j:2 * j]
        joints.effort = values[2 * j:3 * j]
        self.joint_pub.publish(joints)
        torques.engine_torque, torques.compensation_torque = values[2 * j], values[2 * j + 1]
        torques.clutch_torque = values[2 * j + 2]
        torques.load_torque, torques.rod_force = values[3 * j], values[3 * j + 1]
        self.torque_pub.publish(torques)
        self.on_topics += 1

    def _publish_control(self, index, column, with_sample):
        clock, _, engine, _, state = self._messages
        sec, nanosec = divmod(index * self.period_ns, 1_000_000_000)
        clock.clock.sec, clock.clock.nanosec = sec, nanosec
        self.clock_pub.publish(clock)
        if with_sample:
            self._publish_sample(index, column)
        # The actuators' state before the engine state the controller answers: a controller
        # that starts takes over from it.
        for msg in (state, engine):
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        self._fill_actuator_state(state)
        self.actuator_pub.publish(state)
        (engine.crank_angle, engine.speed, engine.load, engine.engine_torque,
         engine.mean_torque) = self.simulation.operating_point(column)
        self.engine_pub.publish(engine)

    def _publish_block(self, index, block):
        msg = self._block
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(index * self.period_ns,
                                                                1_000_000_000)
        msg.first_index, msg.count = index, block.shape[1]
        msg.samples = array('d', block.tobytes())  # rows after rows: channel after channel
        self.block_pub.publish(msg)
        self.blocks_published += 1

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
            # The wall times on CLOCK_MONOTONIC (perf_counter's on Linux): a benchmark reads
            # the other processes' CPU over the same span.
            pace = (f', stepping real-time factor '
                    f'{stepped / (self.last_publish_wall - self.first_publish_wall):.3f}, '
                    f'stepped over monotonic {self.first_publish_wall:.3f} .. '
                    f'{self.last_publish_wall:.3f} s')
        self.get_logger().info(
            f'{self.published} samples published ({self.controls} with the operating point), '
            f'{self.on_topics} on joint_states, {self.blocks_published} blocks, '
            f'{self.commands_received} commands received '
            f'({self.answered} answering a sample), {self.rejected_commands} rejected; '
            f'{latency}{pace}')

    def _finish(self):
        if not self.finished:
            self.finished = True
            self.timer.cancel()
            rest = self.blocks.flush() if self.blocks is not None else None
            if rest is not None:
                self._publish_block(*rest)
            self._report(OK, f'finished at {self.steps * self.period_ns * 1e-9:g} s of sim time')


def main(args=None):
    node_main(SimNode, args)


if __name__ == '__main__':
    main()
