"""Simulation node: the time authority of the kdf graph.

Steps a drivetrain model (``kdf_sim.simulation``) in lockstep with fixed sub-steps, and
after each publish period publishes ``/clock`` and the samples of that instant, all stamped
with the same sim time. Runs as fast as possible (``real_time_factor`` 0) or paced on the
wall clock."""
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from kdf_msgs.msg import ActuatorCommand, ActuatorState, DrivetrainTorques, EngineState
from kdf_sim.common.config import load_config
from kdf_sim.common.validation import InputError
from kdf_sim.dynamics.drivetrain import DEVICES, Driveline
from kdf_sim.dynamics.simulation import Simulation, actuators
from kdf_sim.dynamics.steady import MAX_STEP
from kdf_sim.models.designs import DESIGNS, builtin_design
from kdf_sim.models.engine import HarmonicTorque
from kdf_sim.models.engines import ENGINES, builtin_engine
from kdf_sim.models.profile import Profile, scenario_from_config
from kdf_sim.ros.messages import OK, WARN, diagnostic, stamp_ns, time_msg
from kdf_sim.ros.parameters import DOUBLE_ARRAY, descriptor
from kdf_sim.ros.spin import node_main

# The torque of engine 'harmonic': a 3-cylinder-like mean and 1.5th and 3rd orders (N m).
DEFAULT_TORQUE = {'mean': 170.0, 'orders': [1.5, 3.0], 'amplitudes': [350.0, 90.0], 'phases': [0.0, 0.0]}
MAX_STEPS_PER_CALLBACK = 200  # publish periods per timer callback when paced and behind


LATENCY_WINDOW = 10_000      # samples awaiting their command at most
LATENCY_SAMPLES = 100_000    # latencies kept: the last 100 s at 1 kHz (0.8 MB)

def control_every(publish_rate, control_rate):
    """n: the operating point goes out with every n-th sample. The controller needs it at its
    own rate, not at a 10 kHz sample rate; ``control_rate`` 0 means with every sample."""
    control_rate = control_rate or publish_rate
    every = publish_rate / control_rate
    if control_rate > publish_rate or abs(every - round(every)) > 1e-9 * every:
        raise InputError('control_rate', f'must divide publish_rate {publish_rate:g} Hz (every n-th sample), '
                                         f'got {control_rate:g} Hz')
    return round(every)


class SimNode(Node):
    def __init__(self, defaults=None, **kwargs):
        """``defaults`` replaces the built-in default of any parameter (by name); values
        given on the command line or in a parameter file still win."""
        super().__init__('kdf_sim', **kwargs)
        self.finished = False
        p = self._declare_parameters(defaults or {})
        self.control_every = control_every(p['publish_rate'], p['control_rate'])
        if p['engine'] == 'harmonic':
            engine = HarmonicTorque(p['torque.mean'], list(zip(p['torque.orders'], p['torque.amplitudes'],
                                                                p['torque.phases'])))
        else:
            engine = builtin_engine(p['engine'])
        design = builtin_design(p['design'] or (p['engine'] if p['engine'] in DESIGNS else 'i3_1l0_turbo'))
        e_max = p['actuator.eccentricity_max'] or design.eccentricity_max
        self.eccentricity, self.phase = actuators(e_max, p['actuator.eccentricity_rate_limit'],
                                                  p['actuator.phase_rate_limit'], p['actuator.time_constant'])
        self.simulation = Simulation(engine, p['device'], design.with_parameters(eccentricity_max=e_max),
                                     Profile(p['profile.time'], p['profile.speed_rpm'], p['profile.load']),
                                     self.eccentricity, self.phase, p['step_size'],
                                     Driveline(dyno_bandwidth=p['dyno_bandwidth']), p['load_side'])
        self.simulation.model.excitation_gain = p['engine_gain']
        self.period_ns = round(1e9 / p['publish_rate'])
        self.substeps = max(1, math.ceil(self.period_ns * 1e-9 / p['step_size'] - 1e-9))
        self.duration = p['duration']
        self.real_time_factor = p['real_time_factor']
        self.diagnostics_period_ns = round(p['diagnostics_period'] * 1e9)
        self.wait_subscribers = int(p['wait_subscribers'])
        self.matched_at = None
        self.steps = 0
        self.published = 0  # samples published on joint_states and drivetrain_torques
        self.commands_received = 0
        # Wall time each sample went out, until the command answering it comes back: the loop's
        # latency sim -> controller -> sim, measured where it closes (bounded: see _on_command).
        self.sent = {}
        # The last LATENCY_SAMPLES loop latencies in a ring of fixed size (a growing list of
        # floats grew the sim by 23 MB over a 10-minute run).
        self._latency_ring = np.empty(LATENCY_SAMPLES)
        self.answered = 0
        self.first_publish_wall = self.last_publish_wall = None
        self.rejected_commands = 0
        self.last_rejection = ''
        self.command_rejected = False
        self.saturated = False

        self.add_on_set_parameters_callback(self._on_set_parameters)
        clock_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', clock_qos)
        self.joint_pub = self.create_publisher(JointState, 'joint_states', 100)
        self.engine_pub = self.create_publisher(EngineState, 'engine_state', 100)
        self.torque_pub = self.create_publisher(DrivetrainTorques, 'drivetrain_torques', 100)
        self.actuator_pub = self.create_publisher(ActuatorState, 'actuator_state', 100)
        # The messages are made once and refilled: publish serialises them at once, and
        # constructing them (each with its header and stamps) took a fifth of the graph's time.
        self._messages = (ClockMsg(), JointState(), EngineState(), DrivetrainTorques(), ActuatorState())
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(ActuatorCommand, 'actuator_command', self._on_command, 100)

        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._restart_pacing()
        self.timer = self.create_timer(self._timer_period(), self._on_timer, clock=self.wall)
        self.started = False

    def _declare_parameters(self, defaults):
        specs = {
            'publish_rate': (1000.0, 'Rate of published samples (Hz of sim time)', 1.0, 100000.0, True),
            'step_size': (MAX_STEP, 'Largest integrator step (s); each publish period is split into equal '
                                    'RK4 steps', 1e-7, 1e-2, True),
            'real_time_factor': (0.0, 'Sim seconds per wall second; 0 = as fast as possible', 0.0, 1000.0, False),
            'duration': (0.0, 'Sim time after which the node stops (s); 0 = run until stopped', 0.0, 1e6, True),
            'control_rate': (0.0, 'Rate of engine_state, actuator_state and /clock (Hz of sim time; a divisor of '
                                  'publish_rate); 0 = publish_rate', 0.0, 100000.0, True),
            'diagnostics_period': (1.0, 'Period of the status on /diagnostics (s of sim time)', 0.001, 3600.0, True),
            'wait_subscribers': (0.0, 'Start once joint_states and engine_state have this many subscribers each '
                                      '(and 0.5 s more: discovery runs both ways); 0 = at once', 0.0, 100.0, True),
            'dyno_bandwidth': (1.0, 'Bandwidth of the dynamometer speed control (Hz)', 1e-3, 100.0, True),
            'engine_gain': (1.0, "Factor on the engine's gas torque: an engine unlike the model the table was "
                                 'made for', 0.0, 10.0, True),
            'torque.mean': (DEFAULT_TORQUE['mean'], 'Mean engine torque at full load (N m)', -1e5, 1e5, True),
            'actuator.eccentricity_max': (0.0, "End of travel of the eccentricity e (m); 0 = the design's e_max",
                                          0.0, 1.0, True),
            'actuator.eccentricity_rate_limit': (0.02, 'Largest rate of e (m/s)', 1e-9, 100.0, True),
            'actuator.phase_rate_limit': (3.0, 'Largest rate of the phase beta (rad/s)', 1e-9, 1000.0, True),
            'actuator.time_constant': (0.02, 'Time constant of both actuators (s)', 1e-6, 100.0, True),
        }
        values = {}
        strings = {
            'engine': ('i3_1l0_turbo', f'Engine: {", ".join(sorted(ENGINES))} or harmonic (torque.*)'),
            'device': ('kdf', f'Flywheel: {", ".join(DEVICES)}'),
            'design': ('', "KDF design (built-in, by engine name); empty = the engine's, else i3_1l0_turbo"),
            'load_side': ('dyno', 'Load: dyno (holds the profile speed) or vehicle (road load; profile load only)'),
            'scenario_file': ('', 'YAML file whose run: section (profile, duration) replaces profile.* and duration'),
        }
        for name, (default, text) in strings.items():
            values[name] = self.declare_parameter(name, str(defaults.get(name, default)),
                                                  descriptor(text, read_only=True)).value
        for name, (default, text, low, high, read_only) in specs.items():
            values[name] = self.declare_parameter(
                name, float(defaults.get(name, default)), descriptor(text, low, high, read_only=read_only)).value
        arrays = {
            'profile.time': ([0.0], 'Breakpoint times of the operating profile (s)'),
            'profile.speed_rpm': ([2000.0], 'Engine speed at each breakpoint (rpm)'),
            'profile.load': ([1.0], 'Engine load at each breakpoint (fraction of full load, 0..1)'),
            'torque.orders': (DEFAULT_TORQUE['orders'], 'Orders of the engine torque harmonics (1)'),
            'torque.amplitudes': (DEFAULT_TORQUE['amplitudes'], 'Amplitudes at full load (N m)'),
            'torque.phases': (DEFAULT_TORQUE['phases'], 'Phases (rad): amplitude cos(order angle + phase)'),
        }
        for name, (default, text) in arrays.items():
            values[name] = list(self.declare_parameter(
                name, [float(x) for x in defaults.get(name, default)],
                descriptor(text, read_only=True, kind=DOUBLE_ARRAY)).value)
        if values['scenario_file']:
            values.update(scenario_from_config(load_config(values['scenario_file'])))
        if not len(values['torque.orders']) == len(values['torque.amplitudes']) == len(values['torque.phases']):
            raise InputError('torque', 'orders, amplitudes and phases need the same number of entries')
        return values

    def _on_set_parameters(self, parameters):
        for parameter in parameters:
            if parameter.name == 'real_time_factor':
                self.real_time_factor = parameter.value
                self._restart_pacing()
                self.timer.cancel()
                self.timer = self.create_timer(self._timer_period(), self._on_timer, clock=self.wall)
        return SetParametersResult(successful=True)

    def _timer_period(self):
        if self.real_time_factor == 0.0:
            return 0.0
        return self.period_ns * 1e-9 / self.real_time_factor

    def _restart_pacing(self):
        self.pace_wall0 = time.monotonic()
        self.pace_steps0 = getattr(self, 'steps', 0)

    def _on_timer(self):
        if not self.started and self.wait_subscribers:
            needed = self.wait_subscribers
            if min(self.joint_pub.get_subscription_count(), self.engine_pub.get_subscription_count()) < needed:
                self.matched_at = None
                return
            if self.matched_at is None:
                self.matched_at = time.monotonic()
            if time.monotonic() - self.matched_at < 0.5:
                return
        if not self.started:
            # The initial state goes out from the executor, once the graph's subscriptions exist.
            self.started = True
            self._restart_pacing()
            self._publish(0)
            self._report(OK, 'running')
            return
        if self.real_time_factor == 0.0:
            due = 1  # one sample per callback: in one process the graph stays in lockstep
        else:
            elapsed_sim = (time.monotonic() - self.pace_wall0) * self.real_time_factor
            due = min(MAX_STEPS_PER_CALLBACK,
                      self.pace_steps0 + int(elapsed_sim / (self.period_ns * 1e-9)) - self.steps)
        for _ in range(due):
            if self.duration and self.steps * self.period_ns >= self.duration * 1e9:
                self._finish()
                return
            self._advance()

    def _advance(self):
        self.simulation.advance(self.period_ns * 1e-9)
        self.steps += 1
        t_ns = self.steps * self.period_ns
        self._publish(t_ns)
        if t_ns % self.diagnostics_period_ns < self.period_ns:
            self._report(OK if not self.command_rejected else WARN,
                         'running' if not self.command_rejected else self.last_rejection)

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
            self.sent[t_ns] = now
            if len(self.sent) > LATENCY_WINDOW:
                del self.sent[next(iter(self.sent))]  # never answered: no controller, or lost
        if not self.published:
            self.first_publish_wall = now
        self.last_publish_wall = now
        self.published += 1

    def _fill_actuator_state(self, state):
        e, b = self.eccentricity, self.phase
        if self.command_rejected:
            state.status = ActuatorState.STATUS_REJECTED
        elif self.saturated:
            state.status = ActuatorState.STATUS_AT_LIMIT
        elif e.rate_limited or b.rate_limited:
            state.status = ActuatorState.STATUS_RATE_LIMITED
        else:
            state.status = ActuatorState.STATUS_TRACKING
        state.eccentricity, state.phase = e.position, b.position
        state.eccentricity_rate, state.phase_rate = e.rate, b.rate
        state.eccentricity_command, state.phase_command = e.command, b.command

    def _on_command(self, msg):
        self.commands_received += 1
        sent = self.sent.pop(stamp_ns(msg.input_stamp), None)
        if sent is not None:
            self._latency_ring[self.answered % LATENCY_SAMPLES] = time.perf_counter() - sent
            self.answered += 1
        e, b = msg.eccentricity, msg.phase
        problem = None
        if not (math.isfinite(e) and math.isfinite(b)):
            problem = f'actuator_command rejected: eccentricity {e!r} m and phase {b!r} rad must be finite'
        elif not -1e-9 <= e <= self.eccentricity.high + 1e-9:
            problem = (f'actuator_command rejected: eccentricity {e:g} m outside '
                       f'[0, {self.eccentricity.high:g}] m')
        elif not -math.pi - 1e-9 <= b <= math.pi + 1e-9:
            problem = f'actuator_command rejected: phase {b:g} rad outside [-pi, pi]'
        if problem:
            self.rejected_commands += 1
            self.command_rejected = True
            self.last_rejection = problem
            self._report(WARN, problem)
            return
        self.command_rejected = False
        self.saturated = self.eccentricity.set_command(e) | self.phase.set_command(b)

    def _report(self, level, message):
        self.diagnostics_pub.publish(diagnostic(
            self, level, message, {
                'sim_time_s': f'{self.steps * self.period_ns * 1e-9:.6f}',
                'steps': self.steps, 'rejected_commands': self.rejected_commands,
                'publish_rate_hz': f'{1e9 / self.period_ns:g}', 'substeps': self.substeps,
                'real_time_factor': self.real_time_factor},
            stamp=time_msg(self.steps * self.period_ns)))

    @property
    def controls(self):
        """Samples published with the operating point (engine_state, actuator_state, /clock):
        those of sample index 0, n, 2n ... with n = control_every."""
        return -(-self.published // self.control_every)

    def latencies(self, skip_s=0.5):
        """The loop latencies kept (s), oldest first, without those of the first ``skip_s`` s
        of samples if they are still kept."""
        n, ring = self.answered, self._latency_ring
        if n <= LATENCY_SAMPLES:
            return ring[min(int(skip_s * 1e9 / (self.period_ns * self.control_every)), n):n]
        start = n % LATENCY_SAMPLES
        return np.concatenate((ring[start:], ring[:start]))

    def log_counts(self):
        tail = self.latencies()
        latency = (f'loop latency median {1e3 * np.median(tail):.3f} ms, p99 {1e3 * np.percentile(tail, 99):.3f} ms '
                   f'after the first 0.5 s' if tail.size else 'no loop latency (no command answered a sample)')
        pace = ''
        if self.published > 1:
            pace = (f', stepping real-time factor '
                    f'{(self.published - 1) * self.period_ns * 1e-9 / (self.last_publish_wall - self.first_publish_wall):.3f}')
        self.get_logger().info(f'{self.published} samples published ({self.controls} with the operating point), '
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
