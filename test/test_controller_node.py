"""The controller node: lookup, shaping, the watchdog's fall-back to e = 0 and its
resumption, parameter updates rejected with a reason."""
import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from harness import executor_with, spin_until
from kdf_control.nodes.control_node import ControlNode
from kdf_msgs.msg import ActuatorCommand, ActuatorState, EngineState
from kdf_sim.common.units import RPM
from kdf_sim.ros.messages import stamp_ns, time_msg

TIMEOUT, RATE, E0 = 0.05, 0.02, 0.003


class FakeEngine(Node):
    """Publishes /clock and engine_state in sim time, and records the commands."""

    def __init__(self, context):
        super().__init__('kdf_test_engine', context=context)
        self.clock = self.create_publisher(Clock, '/clock', 10)
        self.state = self.create_publisher(EngineState, 'engine_state', 100)
        self.commands, self.diagnostics = [], []
        self.create_subscription(ActuatorCommand, 'actuator_command', self.commands.append, 1000)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 1000)

    def step(self, t_ns, with_state=True, speed=2000 * RPM, load=1.0):
        self.clock.publish(Clock(clock=time_msg(t_ns)))
        if with_state:
            msg = EngineState(speed=speed, load=load)
            msg.header.stamp = time_msg(t_ns)
            self.state.publish(msg)


@pytest.fixture
def rig(ros_context):
    control = ControlNode(context=ros_context, parameter_overrides=[
        Parameter('mode', value='fixed'), Parameter('fixed.eccentricity', value=E0),
        Parameter('fixed.phase', value=0.4), Parameter('limits.eccentricity_rate', value=0.1),
        Parameter('watchdog.timeout', value=TIMEOUT),
        Parameter('watchdog.fallback_rate', value=RATE)])
    engine = FakeEngine(ros_context)
    with executor_with(ros_context, control, engine) as executor:
        yield executor, control, engine


def run(executor, engine, start_ms, stop_ms, with_state):
    for k in range(start_ms, stop_ms):
        engine.step(k * 1_000_000, with_state)
        # About real time: the watchdog checks on the wall clock.
        deadline = time.monotonic() + 1e-3
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=2e-4)


def test_stale_input_falls_back_to_zero_within_the_stated_time_and_resumes(rig):
    executor, control, engine = rig
    run(executor, engine, 0, 200, True)
    assert engine.commands[-1].mode == ActuatorCommand.MODE_FIXED
    assert engine.commands[-1].eccentricity == pytest.approx(E0)
    last_input_ns = 199 * 1_000_000
    run(executor, engine, 200, 600, False)  # the engine state stops, the clock goes on
    fallback = [c for c in engine.commands if c.mode == ActuatorCommand.MODE_FALLBACK]
    assert fallback, 'no fall-back command'
    zero = next(c for c in fallback if c.eccentricity == 0.0)
    # Stated time: the timeout, then the ramp from E0 at the fall-back rate (plus one watchdog
    # tick).
    assert (stamp_ns(zero.header.stamp) - last_input_ns) * 1e-9 <= TIMEOUT + E0 / RATE + 0.02
    assert (stamp_ns(fallback[0].header.stamp) - last_input_ns) * 1e-9 >= TIMEOUT
    assert any('stale' in s.message for d in engine.diagnostics for s in d.status)
    run(executor, engine, 600, 800, True)  # it comes back
    assert engine.commands[-1].mode == ActuatorCommand.MODE_FIXED
    assert engine.commands[-1].eccentricity == pytest.approx(E0)
    assert spin_until(executor, lambda: any('resumed' in s.message for d in engine.diagnostics
                                            for s in d.status), timeout=5)


def test_invalid_inputs_are_rejected_and_reported(rig):
    executor, control, engine = rig
    run(executor, engine, 0, 50, True)
    answered = len(engine.commands)
    for speed, load in ((float('nan'), 1.0), (100.0, 1.7), (-5.0, 0.5)):
        msg = EngineState(speed=speed, load=load)
        msg.header.stamp = time_msg(50_000_000)
        engine.state.publish(msg)
    assert spin_until(executor, lambda: control.rejected_inputs == 3, timeout=5)
    spin_until(executor, lambda: False, timeout=0.005)  # less than the watchdog's timeout
    # None of them was answered; the last safe command stands; each was reported.
    assert (len(engine.commands) == answered
            and engine.commands[-1].eccentricity == pytest.approx(E0))
    rejected = [s for d in engine.diagnostics for s in d.status if 'rejected' in s.message]
    assert len(rejected) == 3 and all(s.level == s.ERROR for s in rejected)


def test_bad_parameter_updates_are_refused_with_a_reason_and_the_old_value_kept(rig):
    _, control, _ = rig
    for name, value, reason in (('mode', 'turbo', 'mode'), ('mode', 'lookup', 'needs a table'),
                                ('limits.eccentricity_rate', -1.0, 'out of range'),
                                ('fixed.eccentricity', 5.0, 'out of range')):
        result = control.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and reason in result.reason
    assert (control.params['mode'] == 'fixed'
            and control.get_parameter('fixed.eccentricity').value == E0)
    assert control.set_parameters([Parameter('mode', value='off')])[0].successful
    assert control.params['mode'] == 'off'


def test_a_new_controller_takes_over_from_the_actuators_state(rig):
    # The actuators stand at 2 mm, phase -0.3 (a controller ran before): the first engine
    # states wait for their state, and the commands start from it towards the fixed target.
    executor, control, engine = rig
    actuators = engine.create_publisher(ActuatorState, 'actuator_state', 10)
    assert spin_until(executor, lambda: control.count_publishers('actuator_state') == 1, timeout=5)
    run(executor, engine, 0, 20, True)
    assert not engine.commands and control.held_inputs == 20
    state = ActuatorState(eccentricity=0.002, phase=-0.3)
    state.header.stamp = time_msg(20 * 1_000_000)
    actuators.publish(state)
    assert spin_until(executor, lambda: control.taken_over, timeout=5)
    run(executor, engine, 20, 40, True)
    first = engine.commands[0]
    # One millisecond of the rate limits (0.1 m/s, 2 rad/s) away from the actuators' state.
    assert (first.eccentricity == pytest.approx(0.002, abs=1e-12)
            and first.phase == pytest.approx(-0.3))
    assert engine.commands[1].eccentricity == pytest.approx(0.002 + 1e-4)
    assert spin_until(executor, lambda: control.takeover is None, timeout=5)  # unsubscribed


def test_without_a_state_of_the_actuators_the_controller_answers_at_once(rig):
    executor, control, engine = rig
    run(executor, engine, 0, 20, True)
    assert len(engine.commands) == 20 and control.held_inputs == 0
    assert engine.commands[0].eccentricity == 0.0


@pytest.mark.parametrize('e, phase', [(math.nan, 0.0), (0.002, math.inf), (-0.001, 0.0),
                                      (3.0, 0.0), (0.002, 10.0)],
                         ids=['e NaN', 'phase inf', 'e negative', 'e 3 (mm as m)', 'phase 10 rad'])
def test_a_malformed_actuator_state_is_not_taken_over(e, phase, rig):
    executor, control, engine = rig
    actuators = engine.create_publisher(ActuatorState, 'actuator_state', 10)
    assert spin_until(executor, lambda: control.count_publishers('actuator_state') == 1, timeout=5)
    actuators.publish(ActuatorState(eccentricity=e, phase=phase))
    assert spin_until(executor, lambda: any('actuator_state rejected' in s.message
                                            for d in engine.diagnostics for s in d.status),
                      timeout=5)
    assert not control.taken_over and control.shaper.eccentricity == 0.0
    actuators.publish(ActuatorState(eccentricity=0.001, phase=0.2))  # a valid one after it
    assert spin_until(executor, lambda: control.taken_over, timeout=5)
    assert control.shaper.eccentricity == pytest.approx(0.001)
