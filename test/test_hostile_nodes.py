"""Hostile input to the nodes' subscriptions: the examples the fuzzing found, a property-based
fuzz (Hypothesis) of the decisions the nodes take on plain numbers (the controller's
supervisor, the sim's check of commands, its latency ring and pacing, the analysis node's
samples and tracker), and a smaller one against the real nodes spinning in one executor.

Every generated value is one a message field can hold: NaN, +-inf, huge, tiny, negative, zero,
empty or mismatched arrays, long strings, stamps going back or far ahead. The invariants: no
exception; a command is finite and within the actuators' ranges; a rejected input changes
nothing; the watchdog falls back when the input stops; valid input is answered after."""
import contextlib
import math
import signal
from types import SimpleNamespace

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from harness import executor_with, spin_until
from kdf_analysis.nodes.analysis_node import AnalysisNode
from kdf_analysis.orders.joints import (
    FIELDS,
    INVALID_SAMPLE,
    JointPick,
    JointSamples,
    Outcome,
    Unwrap,
)
from kdf_analysis.orders.tracker import MAX_ANGLE, OrderTracker
from kdf_control.nodes.control_node import ControlNode
from kdf_control.scheduling.lookup import Lookup
from kdf_control.scheduling.table import LookupTable, write_table
from kdf_control.supervision.decisions import Level
from kdf_control.supervision.inputs import SPEED_MAX, clock_problem, order_track_problem
from kdf_control.supervision.parameters import MODES, PARAMETERS
from kdf_control.supervision.supervisor import TAKEOVER_WAIT, Supervisor
from kdf_msgs.msg import ActuatorCommand, ActuatorState, EngineState, OrderTrack
from kdf_sim.common.units import CYCLE, REVOLUTION, RPM
from kdf_sim.dynamics.simulation import actuators
from kdf_sim.models.designs import I3_DESIGN
from kdf_sim.nodes.sim_node import SimNode
from kdf_sim.runtime.command_check import ActuatorStatus, CommandCheck, command_problem
from kdf_sim.runtime.latency import LatencyRing
from kdf_sim.runtime.pacing import Pacer
from kdf_sim.runtime.start_gate import StartGate

NAN, INF = math.nan, math.inf
SIGNAL = 'joint_states/crankshaft/velocity'
LONG = 'x' * 20000
MS = 1_000_000  # ns
SEC = 1_000_000_000  # ns
INT32 = (-2 ** 31, 2 ** 31 - 1)
UINT32_MAX = 2 ** 32 - 1
FAST = settings(deadline=None, database=None, max_examples=200,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@contextlib.contextmanager
def no_hang(seconds):
    """Fails (TimeoutError) instead of hanging if the block runs longer than ``seconds``."""
    def fail(*_):
        raise TimeoutError(f'hung for more than {seconds} s')
    previous = signal.signal(signal.SIGALRM, fail)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def values(changes=None):
    """The controller's parameter values: the defaults with ``changes``."""
    return {**{spec.name: spec.default for spec in PARAMETERS}, **(changes or {})}


def table():
    """A table over 1000 .. 3000 rpm and loads 0 .. 1 that records the built-in design."""
    e = I3_DESIGN.eccentricity_max
    lookup = Lookup([1000.0, 3000.0], [0.0, 1.0], [[e / 2, e / 3], [e / 4, e]],
                    [[0.1, 0.2], [-2.0, 2.0]], e, 2 * math.pi / I3_DESIGN.geometry.ratio)
    lookup.design = I3_DESIGN
    return lookup


TABLE = table()


def trimming():
    """A supervisor in mode lookup with the trim on, after one engine state at half load."""
    s = Supervisor(values({'mode': 'lookup', 'trim.enabled': True}), TABLE, wall=0.0)
    s.on_engine_state(0, 2000 * RPM, 0.5, 0.0, False)
    return s


# The examples the fuzzing found (each broke a node or poisoned its state before the fix).
@pytest.mark.parametrize('speed, amplitude, line', [
    (200.0, 1e308, 'order_tracks rejected: order 1.5 with amplitude 1e+308 at speed 200 rad/s '
                   'gives no finite trim step; trims kept'),
    (1e-300, 1.0, 'order_tracks rejected: order 1.5 with amplitude 1 at speed 1e-300 rad/s gives '
                  'no finite trim step; trims kept'),
    (3000.0, 1.0, 'order_tracks rejected: speed 3000 rad/s must be in (0, 2094]'),
    (200.0, -1.0, 'order_tracks rejected: order 1.5 with amplitude -1: must be >= 0'),
], ids=['amplitude 1e308', 'speed 1e-300', 'rpm as rad/s', 'amplitude negative'])
def test_an_order_track_that_would_poison_the_trim_is_rejected(speed, amplitude, line):
    # Before: a NaN trim for good (every later target and trim NaN), or a trim from nonsense.
    s = trimming()
    s.trim.eccentricity, s.trim.phase = 1e-4, 0.05
    decision = s.on_order_track(SIGNAL, speed, [1.5], [amplitude], [0.3])
    assert [(r.level, r.message) for r in decision.reports] == [(Level.WARN, line)]
    assert s.rejected_tracks == 1 and (s.trim.eccentricity, s.trim.phase) == (1e-4, 0.05)
    command = s.on_engine_state(MS, 2000 * RPM, 0.5, 1e-3, False).command
    assert all(math.isfinite(v) for v in (command.eccentricity_target, command.phase_target,
                                           command.eccentricity_trim, command.phase_trim))
    assert (command.eccentricity_trim, command.phase_trim) == (1e-4, 0.05)


def test_a_clock_before_zero_is_not_taken():
    # Before: rclpy's own /clock subscription raised ValueError and the controller died.
    assert clock_problem(-5) == '/clock rejected: clock.sec -5 must be >= 0 (a time before 0); ' \
                                'not taken'
    assert clock_problem(0) is None and clock_problem(INT32[1]) is None
    s = Supervisor(values(), None, wall=0.0)
    decision = s.on_clock(INT32[0])
    assert [r.level for r in decision.reports] == [Level.WARN] and s.rejected_clocks == 1
    assert not s.on_clock(7).reports and s.rejected_clocks == 1


def test_positions_far_apart_are_unwrapped_without_overflow():
    # Before: 1e308 then -1e308 raised OverflowError (round of inf) in the analysis node.
    unwrap = Unwrap()
    assert unwrap.unwrap(1e308) == 1e308  # beyond MAX_ANGLE: as it is (the tracker skips it)
    assert unwrap.unwrap(-1e308) == -1e308
    assert unwrap.unwrap(0.5) == 0.5 and unwrap.offset == 0.0
    assert math.isnan(unwrap.unwrap(NAN)) and unwrap.last == 0.5  # changes nothing


def test_turns_added_without_end_start_the_unwrapping_again():
    # A position stepping back by ~MAX_ANGLE again and again would add turns without end.
    unwrap = Unwrap()
    out = [unwrap.unwrap(a) for a in (0.0, 0.9 * MAX_ANGLE) * 4]
    assert all(abs(a) <= MAX_ANGLE for a in out)
    assert abs(out[2] - 0.9 * MAX_ANGLE) <= math.pi  # 0 after it: whole turns added
    assert out[3] == 0.9 * MAX_ANGLE  # would be 1.8e12: started again from the position


def joints(names, position, velocity, effort=None):
    return SimpleNamespace(name=list(names), position=list(position), velocity=list(velocity),
                           effort=list(effort if effort is not None else [0.0] * len(velocity)))


@pytest.mark.parametrize('msg, nanosec', [
    (joints(['crankshaft'], [1e20], [300.0]), 0),  # before: the tracker hung on it
    (joints(['crankshaft'], [-1e13], [300.0]), 0),
    (joints(['crankshaft'], [1.0], [1e308 * 10]), 0),
    (joints(['crankshaft'], [NAN], [300.0]), 0),
    (joints(['crankshaft'], [1.0], [300.0]), SEC),  # a stamp not normalised
    (joints(['crankshaft'], [1.0], [300.0]), UINT32_MAX),
], ids=['position 1e20', 'position -1e13', 'velocity inf', 'position NaN', 'nanosec 1e9',
        'nanosec 2^32-1'])
def test_a_sample_out_of_range_is_invalid_and_changes_nothing(msg, nanosec):
    samples = JointSamples(JointPick('crankshaft', 'velocity'))
    assert samples.take(joints(['crankshaft'], [2.0], [300.0]), 1, 0)[0] is Outcome.TRACKED
    with no_hang(5):
        assert samples.take(msg, 2, nanosec) == (Outcome.INVALID, None)
    assert (samples.unwrap.last, samples.unwrap.offset, samples.last_ns) == (2.0, 0.0, SEC)
    assert INVALID_SAMPLE == ('a NaN or infinite value, an angle or speed beyond +-1e+12, or a '
                              'stamp with nanosec >= 1e9')


def test_an_integrated_angle_far_ahead_starts_the_integral_again():
    # A stamp 2^31 s ahead at 1e9 rad/s would integrate to 2e18 rad: no tracker takes that.
    samples = JointSamples(JointPick('crankshaft', 'effort', angle_from_speed=True), True)
    msg = joints(['crankshaft'], [0.0], [1e9])
    assert samples.take(msg, 0, 0) == (Outcome.TRACKED, (0.0, 0.0, 0.0))
    outcome, sample = samples.take(msg, INT32[1], 0)
    assert outcome is Outcome.TRACKED and sample.angle == 0.0  # started again there
    # 1 ms on: 1e6 rad (times are float seconds: ~0.2 us apart at 2^31 s).
    assert samples.take(msg, INT32[1], MS)[1].angle == pytest.approx(1e6, rel=1e-3)


def test_a_valid_stream_after_hostile_samples_is_tracked():
    samples = JointSamples(JointPick('crankshaft', 'velocity'))
    tracker = OrderTracker([1.5, 3.0], CYCLE, REVOLUTION)
    with no_hang(10):
        for msg, sec in ((joints(['crankshaft'], [1e20], [1.0]), 5),
                         (joints(['crankshaft'], [0.9 * MAX_ANGLE], [1e300]), 6),
                         (joints(['crankshaft'], [-0.9 * MAX_ANGLE], [1.0]), 7)):
            outcome, sample = samples.take(msg, sec, 0)
            if sample is not None:
                tracker.feed_sample(*sample)
        estimates = clean_stream(samples, tracker, 10 * SEC)
    assert len(estimates) >= 2
    assert all(e.speed == pytest.approx(300.0, rel=1e-3) for e in estimates)
    assert all(np.isfinite(e.amplitudes).all() for e in estimates)


def clean_stream(samples, tracker, t0_ns, count=150, wrap=None, speed=300.0):
    """Feeds ``count`` valid samples at 1 kHz from ``t0_ns``: a shaft at ``speed`` rad/s, its
    velocity with an order 1.5; the estimates."""
    estimates = []
    for k in range(count):
        angle = speed * k * 1e-3
        position = math.fmod(angle, wrap) if wrap else angle
        msg = joints(['crankshaft'], [position], [speed + math.cos(1.5 * angle)], [1.0])
        t_ns = t0_ns + k * MS
        outcome, sample = samples.take(msg, t_ns // SEC, t_ns % SEC)
        assert outcome in (Outcome.TRACKED, Outcome.RESTARTED)
        estimates += tracker.feed_sample(*sample)
    return estimates


# Strategies: values a message field can hold, hostile and realistic mixed.
SPECIAL = [NAN, INF, -INF, 0.0, -0.0, 5e-324, 1e-300, -1e-300, 1e-9, -1e-9, 1.0, -1.0, math.pi,
           -math.pi, math.pi + 1e-6, 2 * math.pi, 10.0, 100.0, 3000.0, 1e12, -1e12, 1e20, 1e300,
           -1e300, 1.7976931348623157e308, -1.7976931348623157e308]
ANY = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(SPECIAL))


def mixed(low, high):
    """Floats in [low, high] three times in four (the valid path runs), else anything."""
    valid = st.floats(low, high)
    return st.integers(0, 3).flatmap(lambda k: ANY if k == 0 else valid)


SECONDS = st.one_of(st.integers(*INT32), st.integers(0, 30), st.sampled_from(INT32))
NANOSECONDS = st.one_of(st.integers(0, SEC - 1), st.integers(0, UINT32_MAX),
                        st.sampled_from([0, SEC - 1, SEC, UINT32_MAX]))
NAMES = st.sampled_from(['crankshaft', 'flywheel', '', LONG, 'crankshaft ', 'CRANKSHAFT'])
SIGNALS = st.sampled_from([SIGNAL] * 4 + ['', LONG, 'joint_states/flywheel/velocity'])
ORDERS = st.lists(st.one_of(st.sampled_from([1.5, 3.0, 1.4999999999999998, 1.5 + 1e-9]), ANY),
                  max_size=4)


def float_list(low, high, max_size=4):
    return st.lists(mixed(low, high), max_size=max_size)


PARAMETER_SETS = st.fixed_dictionaries({
    'mode': st.sampled_from(MODES + ('lookup', 'lookup')),
    'fixed.eccentricity': st.floats(0.0, 1.0),
    'fixed.phase': st.floats(-math.pi, math.pi),
    'command_period': st.one_of(st.just(0.0), st.floats(0.0, 10.0)),
    'limits.eccentricity_max': st.one_of(st.just(0.003), st.floats(1e-6, 1.0)),
    'limits.eccentricity_rate': st.floats(1e-9, 100.0),
    'limits.phase_rate': st.floats(1e-9, 1000.0),
    'dead_band.eccentricity': st.floats(0.0, 0.01), 'dead_band.phase': st.floats(0.0, 1.0),
    'watchdog.timeout': st.floats(1e-4, 60.0), 'watchdog.wall_timeout': st.floats(0.01, 600.0),
    'watchdog.fallback_rate': st.floats(1e-9, 100.0),
    'trim.enabled': st.sampled_from([True, True, False]),
    'trim.inertia': st.floats(1e-6, 100.0), 'trim.gain': st.floats(1e-6, 1.0),
    'trim.max_eccentricity': st.floats(0.0, 0.1), 'trim.max_phase': st.floats(0.0, math.pi)})

@st.composite
def tracks(draw):
    """An order_tracks event: three in four with arrays of one length holding the main order."""
    signal, speed = draw(SIGNALS), draw(mixed(1.0, SPEED_MAX))
    if draw(st.integers(0, 3)):
        n = draw(st.integers(1, 3))
        orders = draw(st.lists(st.sampled_from([1.5, 3.0, 4.5]), min_size=n - 1, max_size=n - 1))
        orders.insert(draw(st.integers(0, n - 1)),
                      draw(st.sampled_from([1.5, 1.4999999999999998])))
        amplitudes = draw(st.lists(mixed(0.0, 10.0), min_size=n, max_size=n))
        phases = draw(st.lists(mixed(-math.pi, math.pi), min_size=n, max_size=n))
    else:
        orders = draw(ORDERS)
        amplitudes, phases = draw(float_list(0.0, 10.0)), draw(float_list(-math.pi, math.pi))
    return 'track', signal, speed, orders, amplitudes, phases


WALL_STEPS = st.one_of(st.floats(0.0, 0.01), st.floats(0.0, 0.01), st.floats(0.0, 3.0))
EVENTS = st.one_of(
    st.tuples(st.just('engine'), SECONDS, NANOSECONDS, mixed(0.0, SPEED_MAX), mixed(0.0, 1.0),
              WALL_STEPS, st.booleans()),
    st.tuples(st.just('actuator'), mixed(0.0, 0.003), mixed(-math.pi, math.pi)),
    tracks(),
    st.tuples(st.just('tick'), st.one_of(st.integers(0, 10 ** 10), st.integers(0, 2 ** 62)),
              WALL_STEPS),
    st.tuples(st.just('clock'), SECONDS),
    st.tuples(st.just('configure'), PARAMETER_SETS))


def supervisor_state(s):
    """What a rejected input must leave as it was (counters of rejections apart)."""
    shaper = s.shaper
    trim = (s.trim.eccentricity, s.trim.phase) if s.trim is not None else None
    return (shaper.eccentricity, shaper.phase, shaper.target, shaper.saturated, trim,
            s.received_inputs, s.commands, s.held_inputs, s.taken_over, s.stale,
            s.last_input_ns, s.last_input_wall, s.last_load, s.last_command_ns,
            s.first_input_wall, s.parameters)


def check_decision(s, decision):
    """A command finite and within the travel and phase range (the sim takes it); reports
    on one bounded line."""
    for report in decision.reports:
        assert '\n' not in report.message and len(report.message) < 250, report.message
    command = decision.command
    if command is None:
        return
    fields = (command.eccentricity, command.phase, command.eccentricity_target,
              command.phase_target, command.eccentricity_trim, command.phase_trim)
    assert all(isinstance(v, float) and math.isfinite(v) for v in fields), command
    assert 0.0 <= command.eccentricity <= s.shaper.eccentricity_max
    assert -math.pi <= command.phase <= math.pi
    assert command.mode in (*MODES, 'fallback')
    assert command_problem(command.eccentricity, command.phase, s.shaper.eccentricity_max) is None


def apply(s, event, clock):
    """Runs one event on the supervisor ``s``; ``clock`` holds the wall time (s) and the sim
    time of the ticks (ns). The decision and whether the input was rejected."""
    kind, *args = event
    counts = (s.rejected_inputs, s.rejected_tracks, s.rejected_clocks)
    if kind == 'engine':
        sec, nanosec, speed, load, dwall, publisher = args
        clock['wall'] += dwall
        decision = s.on_engine_state(sec * SEC + nanosec, speed, load, clock['wall'], publisher)
    elif kind == 'actuator':
        decision = s.on_actuator_state(*args)
    elif kind == 'track':
        decision = s.on_order_track(*args)
    elif kind == 'tick':
        clock['now'], clock['wall'] = args[0], clock['wall'] + args[1]
        decision = s.on_tick(clock['now'], clock['wall'])
    elif kind == 'clock':
        decision = s.on_clock(args[0])
    else:
        parameters = values(args[0])
        assert s.refusal(parameters) is None  # every value within its declared range
        s.configure(parameters)
        return None, False
    rejected = (s.rejected_inputs, s.rejected_tracks, s.rejected_clocks) != counts
    if kind == 'actuator':
        rejected = any(r.level is Level.WARN for r in decision.reports)
    return decision, rejected


@FAST
@given(parameters=PARAMETER_SETS, events=st.lists(EVENTS, min_size=5, max_size=40))
def test_fuzz_the_supervisor(parameters, events):
    s = Supervisor(values(parameters), TABLE, wall=0.0)
    clock = {'wall': 0.0, 'now': 0}
    for event in events:
        before = supervisor_state(s)
        decision, rejected = apply(s, event, clock)
        if decision is None:
            continue
        check_decision(s, decision)
        if rejected:
            assert decision.command is None
            assert supervisor_state(s) == before, event
    if s.last_input_ns is None:
        return
    # The input stops: the watchdog falls back and ramps e to 0 (in wall time; the stamps may
    # be anywhere).
    wall = max(clock['wall'], s.last_input_wall) + s.parameters['watchdog.wall_timeout'] + 1.0
    decision = s.on_tick(clock['now'], wall)
    check_decision(s, decision)
    assert decision.command.mode == 'fallback' and s.stale
    ramp_ns = math.ceil(s.shaper.eccentricity / s.shaper.fallback_rate * 1e9) + SEC
    decision = s.on_tick(clock['now'] + ramp_ns, wall + 0.01)
    check_decision(s, decision)
    assert decision.command.mode == 'fallback' and decision.command.eccentricity == 0.0
    # A valid engine state after it is answered in the chosen mode.
    wall += TAKEOVER_WAIT + 1.0
    decision = s.on_engine_state(3 * SEC, 2000 * RPM, 0.5, wall, False)
    check_decision(s, decision)
    assert decision.command is not None and decision.command.mode == s.parameters['mode']
    assert not s.stale and s.last_input_ns == 3 * SEC


@FAST
@given(eccentricity_max=st.floats(1e-6, 1.0),
       commands=st.lists(st.tuples(mixed(0.0, 0.003), mixed(-math.pi, math.pi),
                                   st.floats(0.0, 1.0)), max_size=30))
def test_fuzz_the_sims_check_of_commands(eccentricity_max, commands):
    e, b = actuators(eccentricity_max, 0.02, 3.0, 0.02)
    check = CommandCheck(e, b)
    for eccentricity, phase, dt in commands:
        before = (e.command, b.command, check.saturated)
        problem = check.receive(eccentricity, phase)
        assert problem == command_problem(eccentricity, phase, eccentricity_max)
        if problem:
            assert (e.command, b.command, check.saturated) == before
            assert check.status() is ActuatorStatus.REJECTED
            assert '\n' not in problem and len(problem) < 200
        else:
            assert 0.0 <= e.command <= eccentricity_max and -math.pi <= b.command <= math.pi
            assert check.status() is not ActuatorStatus.REJECTED
        e.step(dt)
        b.step(dt)
        assert 0.0 <= e.position <= eccentricity_max and -math.pi <= b.position <= math.pi
        assert math.isfinite(e.rate) and math.isfinite(b.rate)


STAMPS = st.one_of(st.integers(0, 20), st.integers(-2 ** 63, 2 ** 63))


@FAST
@given(events=st.lists(st.tuples(st.booleans(), STAMPS, st.floats(0.0, 1e6)), max_size=60))
def test_fuzz_the_latency_ring(events):
    ring = LatencyRing(MS, window=5, size=8)
    sends = 0
    for sent, stamp, wall in events:
        if sent:
            ring.sent(stamp, wall)
            sends += 1
        else:
            ring.answer(stamp, wall)
        assert len(ring._sent) <= 5 and ring.answered <= sends
    kept = ring.latencies(0.0)
    assert kept.size == min(ring.answered, 8) and np.isfinite(kept).all()


@FAST
@given(factor=st.one_of(st.just(0.0), st.floats(1e-6, 1000.0)),
       times=st.lists(st.floats(0.0, 1e9), max_size=20), fewest=st.lists(st.integers(0, 5)))
def test_fuzz_pacing_and_the_start_gate(factor, times, fewest):
    pacer, steps = Pacer(1e-3, factor, 0.0), 0
    gate = StartGate(2)
    for now, count in zip(sorted(times), fewest + [2] * len(times), strict=False):
        due = pacer.due(now, steps)
        assert 0 <= due <= pacer.max_due and isinstance(due, int)
        steps += due
        was_open = gate.open
        assert gate.update(count, now) == gate.open and (gate.open or not was_open)


@st.composite
def joint_messages(draw):
    """JointState contents: three in four name the crankshaft with arrays as long as the names
    (their values then decide), the others anything."""
    if draw(st.integers(0, 3)):
        names = draw(st.lists(NAMES, max_size=2))
        names.insert(draw(st.integers(0, len(names))), 'crankshaft')
        arrays = [draw(st.lists(mixed(-10.0, 10.0), min_size=len(names), max_size=len(names)))
                  for _ in range(3)]
    else:
        names = draw(st.lists(NAMES, max_size=3))
        arrays = [draw(float_list(-10.0, 10.0, max_size=3)) for _ in range(3)]
    return SimpleNamespace(name=names, position=arrays[0], velocity=arrays[1], effort=arrays[2])


SAMPLE_EVENTS = st.one_of(st.tuples(joint_messages(), SECONDS, NANOSECONDS),
                          st.tuples(st.just('valid'), st.integers(1, 50), st.just(0)))


@FAST
@given(field=st.sampled_from(FIELDS), from_speed=st.booleans(),
       wrap=st.sampled_from([None, REVOLUTION, CYCLE]),
       events=st.lists(SAMPLE_EVENTS, max_size=40))
def test_fuzz_the_analysis_samples_and_tracker(field, from_speed, wrap, events):
    samples = JointSamples(JointPick('crankshaft', field, angle_from_speed=from_speed), from_speed)
    tracker = OrderTracker([1.5, 3.0], CYCLE, REVOLUTION)
    times = []
    valid = {'angle': 0.0, 'ns': 0}
    with no_hang(10):
        for msg, sec, nanosec in events:
            if msg == 'valid':  # a few samples of a shaft at 300 rad/s go on between them
                valid['angle'] += 0.3 * sec
                valid['ns'] += sec * MS
                angle = valid['angle'] if wrap is None else math.fmod(valid['angle'], wrap)
                msg = joints(['crankshaft'], [angle], [300.0], [1.0])
                sec, nanosec = divmod(valid['ns'], SEC)
            before = (samples.unwrap.last, samples.unwrap.offset, samples.last_ns,
                      samples.speed_angle._last)
            outcome, sample = samples.take(msg, sec, nanosec)
            if outcome in (Outcome.MISSING, Outcome.INVALID):
                assert sample is None
                assert (samples.unwrap.last, samples.unwrap.offset, samples.last_ns,
                        samples.speed_angle._last) == before
                continue
            assert math.isfinite(sample.value) and abs(sample.angle) <= MAX_ANGLE
            times.append(sample.time)
            for estimate in tracker.feed_sample(*sample):
                assert min(times) <= estimate.time <= max(times)
        # Valid input after it all, from a time going back (a sim or bag started again), is
        # tracked. (Going on instead may leave the angle beyond 1e9 rad, where the tracker
        # gives nothing: test_a_shaft_past_1e9_rad_is_tracked.)
        starts = [t for t in (0, INT32[0] * SEC) if samples.last_ns is None or t < samples.last_ns]
        if not starts:
            return  # the last sample at the earliest stamp: no time before it
        estimates = clean_stream(samples, tracker, starts[0], wrap=wrap)
    assert estimates and all(e.speed == pytest.approx(300.0, rel=1e-3) for e in estimates)
    assert all(np.isfinite(e.amplitudes).all() for e in estimates)


def test_order_track_checks_at_the_edges():
    assert order_track_problem(SPEED_MAX, [1.5], [0.0], [math.pi], 1.5) is None
    assert order_track_problem(5e-324, [1.5], [1.0], [0.0], 1.5) is None  # the trim refuses it
    assert order_track_problem(200.0, [3.0], [-1.0], [NAN], 1.5) is None  # not the main order


def test_a_shaft_past_1e9_rad_is_tracked():
    # 1e9 rad is 37 days at 3000 rpm: a rig or sim left running, or a bag of one.
    tracker = OrderTracker([1.5, 3.0], CYCLE, REVOLUTION)
    estimates = []
    for k in range(300):
        angle = 1e9 + 0.3 * k
        estimates += tracker.feed_sample(k * 1e-3, angle, 300.0 + math.cos(1.5 * angle))
    assert len(estimates) >= 10


# The real nodes: sim, controller (mode lookup, trim on) and analysis on one executor.
def stamp(sec, nanosec):
    return Time(sec=sec, nanosec=nanosec)


def header(sec, nanosec, frame=''):
    return Header(stamp=stamp(sec, nanosec), frame_id=frame)


def header_at(t_ns, frame=''):
    return header(t_ns // SEC, t_ns % SEC, frame)


def ros_messages():
    """Strategies of the messages of every topic the nodes subscribe to, by topic."""
    floats = mixed(-10.0, 10.0)
    arrays = float_list(-10.0, 10.0)
    return {
        'actuator_command': st.builds(
            lambda h, mode, e, b, rest, sec, ns: ActuatorCommand(
                header=h, mode=mode, eccentricity=e, phase=b, eccentricity_target=rest[0],
                phase_target=rest[1], eccentricity_trim=rest[2], phase_trim=rest[3],
                input_stamp=stamp(sec, ns)),
            st.builds(header, SECONDS, NANOSECONDS, st.just('fuzz')), st.integers(0, 255),
            mixed(0.0, 0.003), mixed(-math.pi, math.pi), st.tuples(floats, floats, floats, floats),
            SECONDS, NANOSECONDS),
        'engine_state': st.builds(
            lambda h, speed, load, rest: EngineState(
                header=h, speed=speed, load=load, crank_angle=rest[0], engine_torque=rest[1],
                mean_torque=rest[2]),
            st.builds(header, SECONDS, NANOSECONDS, st.sampled_from(['', LONG])),
            mixed(0.0, SPEED_MAX), mixed(0.0, 1.0), st.tuples(floats, floats, floats)),
        'actuator_state': st.builds(
            lambda h, status, e, b: ActuatorState(header=h, status=status, eccentricity=e,
                                                  phase=b),
            st.builds(header, SECONDS, NANOSECONDS, st.just('')), st.integers(0, 255),
            mixed(0.0, 0.003), mixed(-math.pi, math.pi)),
        'order_tracks': st.builds(
            lambda h, track, unit, window: OrderTrack(
                header=h, signal=track[1], unit=unit, speed=track[2], orders=track[3],
                amplitudes=track[4], phases=track[5], amplitude_uncertainties=window[1],
                window_angle=window[0], window_duration=window[0], overall_level=window[0]),
            st.builds(header, SECONDS, NANOSECONDS, st.just('')), tracks(),
            st.sampled_from(['rad/s', '', LONG]), st.tuples(floats, arrays)),
        'joint_states': st.builds(
            lambda h, msg: JointState(header=h, name=msg.name, position=msg.position,
                                      velocity=msg.velocity, effort=msg.effort),
            st.builds(header, SECONDS, NANOSECONDS, st.just('')), joint_messages()),
        '/clock': st.builds(lambda sec, ns: Clock(clock=stamp(sec, ns)), SECONDS, NANOSECONDS),
    }


# The message type of every topic the nodes subscribe to.
KINDS = {'actuator_command': ActuatorCommand, 'engine_state': EngineState,
         'actuator_state': ActuatorState, 'order_tracks': OrderTrack, 'joint_states': JointState,
         '/clock': Clock}


@pytest.fixture
def graph(ros_context, tmp_path):
    path = tmp_path / 'table.yaml'
    zeros = np.zeros((2, 2))
    write_table(LookupTable(I3_DESIGN.engine, I3_DESIGN, TABLE.speed_rpm, TABLE.load,
                            TABLE.eccentricity, TABLE.phase, zeros.astype(bool), zeros, zeros),
                path)
    # The sim never starts (it waits for 100 subscribers, and looks every 10 s): the fuzzer's
    # messages are all the nodes get.
    sim = SimNode(context=ros_context,
                  parameter_overrides=[Parameter('real_time_factor', value=1e-4),
                                       Parameter('wait_subscribers', value=100.0)])
    control = ControlNode(context=ros_context, parameter_overrides=[
        Parameter('mode', value='lookup'), Parameter('table_file', value=str(path)),
        Parameter('trim.enabled', value=True)])
    analysis = AnalysisNode(context=ros_context)
    probe = Node('kdf_test_fuzzer', context=ros_context)
    qos = QoSProfile(depth=1000)
    pubs = {topic: probe.create_publisher(kind, topic, qos) for topic, kind in KINDS.items()}
    commands = []  # the controller's (the fuzzer's have frame_id 'fuzz')
    probe.create_subscription(ActuatorCommand, 'actuator_command',
                              lambda m: m.header.frame_id != 'fuzz' and commands.append(m),
                              10000)
    # What the sim's check decided about every command it received.
    received = []
    receive = sim.commands.receive

    def recording(e, phase):
        problem = receive(e, phase)
        received.append((e, phase, problem))
        return problem
    sim.commands.receive = recording
    with executor_with(ros_context, sim, control, analysis, probe) as executor:
        assert spin_until(executor, lambda: all(p.get_subscription_count() > 0
                                                for p in pubs.values()), 10)
        # The controller takes over from a valid actuators' state: it answers at once after.
        pubs['actuator_state'].publish(ActuatorState(eccentricity=0.001, phase=0.2))
        assert spin_until(executor, lambda: control.taken_over, 5)
        yield SimpleNamespace(executor=executor, sim=sim, control=control, analysis=analysis,
                              pubs=pubs, commands=commands, received=received, rounds=0)


def spin_for(graph, seconds):
    spin_until(graph.executor, lambda: False, seconds)  # a node's exception is raised here


def check_commands(graph):
    """Every command the controller published is finite and within the actuators' ranges,
    and the sim took every one of them."""
    e_max = graph.control.shaper.eccentricity_max
    commands = list(graph.commands)
    spin_for(graph, 0.1)  # the sim receives them too
    for c in commands:
        fields = (c.eccentricity, c.phase, c.eccentricity_target, c.phase_target,
                  c.eccentricity_trim, c.phase_trim)
        assert all(math.isfinite(v) for v in fields), c
        assert 0.0 <= c.eccentricity <= e_max and -math.pi <= c.phase <= math.pi
    taken = {(e, b) for e, b, problem in graph.received if problem is None}
    assert {(c.eccentricity, c.phase) for c in commands} <= taken


def answered_after(graph):
    """Valid input on every topic is answered after the fuzzing."""
    g, executor = graph, graph.executor
    g.rounds += 1
    # /clock: one before 0 refused, a valid one taken.
    refused = g.control.supervisor.rejected_clocks
    g.pubs['/clock'].publish(Clock(clock=stamp(-1, 0)))
    assert spin_until(executor, lambda: g.control.supervisor.rejected_clocks == refused + 1, 5)
    g.pubs['/clock'].publish(Clock(clock=stamp(10 ** 6 + g.rounds, 0)))
    assert spin_until(executor, lambda: g.control.get_clock().now().nanoseconds
                      == (10 ** 6 + g.rounds) * SEC, 5)
    # engine_state: answered by a command the sim takes.
    t_ns = (10 ** 6 + g.rounds) * SEC
    g.pubs['engine_state'].publish(EngineState(header=header_at(t_ns), speed=2000 * RPM,
                                               load=0.5))
    assert spin_until(executor, lambda: any(c.input_stamp.sec * SEC + c.input_stamp.nanosec
                                            == t_ns for c in g.commands), 5)
    # actuator_command: taken by the sim.
    g.pubs['actuator_command'].publish(ActuatorCommand(header=header_at(0, 'fuzz'),
                                                       eccentricity=0.00123, phase=0.321))
    assert spin_until(executor, lambda: (0.00123, 0.321, None) in g.received, 5)
    # joint_states: a clean stream from a time going back is tracked.
    last = g.analysis.samples.last_ns
    starts = [t for t in (0, INT32[0] * SEC) if last is None or t < last]
    if not starts:
        return  # the last sample at the earliest stamp: no time before it
    tracks = g.analysis.tracks
    for k in range(150):
        angle = 300.0 * k * 1e-3
        t = starts[0] + k * MS
        g.pubs['joint_states'].publish(JointState(
            header=header_at(t), name=['crankshaft'], position=[angle],
            velocity=[300.0 + math.cos(1.5 * angle)], effort=[0.0]))
    assert spin_until(executor, lambda: g.analysis.tracks >= tracks + 2, 5)


TOPICS = ('actuator_command', 'engine_state', 'actuator_state', 'order_tracks', 'joint_states',
          '/clock')


@settings(max_examples=6, deadline=None, database=None,
          phases=(Phase.explicit, Phase.generate),  # shrinking a graph would take minutes
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                 HealthCheck.data_too_large])
@given(data=st.data())
def test_fuzz_the_real_nodes(graph, data):
    strategies = ros_messages()
    batch = {topic: data.draw(st.lists(strategies[topic], min_size=8, max_size=12), label=topic)
             for topic in TOPICS}
    for i in range(12):
        for topic in TOPICS:
            if i < len(batch[topic]):
                graph.pubs[topic].publish(batch[topic][i])
        spin_for(graph, 0.02)  # /clock is taken at a depth of 1
    spin_for(graph, 0.2)
    check_commands(graph)
    answered_after(graph)
    check_commands(graph)


@pytest.mark.parametrize('wait', [-1, 101, 10 ** 9])
def test_the_replay_node_refuses_a_count_of_subscribers_out_of_range(ros_context, wait):
    # Before: -1 started at once and 10^9 waited for ever, without a word.
    from rclpy.exceptions import InvalidParameterValueException

    from kdf_analysis.nodes.replay_node import ReplayNode
    with pytest.raises(InvalidParameterValueException) as error:
        ReplayNode(context=ros_context, parameter_overrides=[
            Parameter('wait_subscribers', value=wait), Parameter('bag', value='no-such-bag')])
    assert str(error.value).endswith(f'Parameter wait_subscribers out of range. Min: 0, Max: '
                                     f'100, value: {wait}: wait_subscribers')
