"""The controller's supervisor without ROS: the modes, command_period gating, the reset on a
time jump back, the takeover from the actuators' state, the watchdog's staleness in sim and
wall time, its fall-back ramp and the resumption. Times: sim in integer ns, wall in s."""
import pytest

from kdf_control.scheduling.lookup import Lookup
from kdf_control.supervision.decisions import Level
from kdf_control.supervision.parameters import PARAMETERS
from kdf_control.supervision.supervisor import TAKEOVER_WAIT, WALL_GRACE, Supervisor
from kdf_sim.common.units import RPM

MS = 1_000_000  # ns
E0, RATE, FALLBACK, TIMEOUT = 0.003, 0.1, 0.02, 0.05
FIXED = {'mode': 'fixed', 'fixed.eccentricity': E0, 'fixed.phase': 0.4,
         'limits.eccentricity_rate': RATE, 'limits.phase_rate': 2.0,
         'watchdog.timeout': TIMEOUT, 'watchdog.fallback_rate': FALLBACK}
# e over speed (1000, 3000 rpm) and load (0, 1); the phase 0.1 rad everywhere.
TABLE = Lookup([1000.0, 3000.0], [0.0, 1.0], [[0.001, 0.002], [0.0005, 0.001]],
               [[0.1, 0.1], [0.1, 0.1]], 0.003)


def values(changes=None):
    """The controller's parameter values: the defaults with ``changes``."""
    return {**{spec.name: spec.default for spec in PARAMETERS}, **(changes or {})}


def supervisor(changes=FIXED, lookup=None):
    return Supervisor(values(changes), lookup, wall=0.0)


def feed(s, start_ms, stop_ms, publisher=False, speed=2000 * RPM, load=1.0):
    """Engine states every ms of sim time, as many ms of wall time apart; the decisions."""
    return [s.on_engine_state(k * MS, speed, load, k * 1e-3, publisher)
            for k in range(start_ms, stop_ms)]


def commands(decisions):
    return [d.command for d in decisions if d.command is not None]


def messages(decisions):
    return [(r.level, r.message) for d in decisions for r in d.reports]


def test_off_commands_e_zero_with_the_phase_held():
    s = supervisor({'mode': 'off'})
    s.shaper.phase = 0.7
    command = commands(feed(s, 0, 5))[-1]
    assert command.mode == 'off' and command.eccentricity == 0.0
    assert command.phase == pytest.approx(0.7) and command.phase_target == command.phase
    assert command.eccentricity_target == 0.0


def test_fixed_ramps_to_its_values_at_the_rate_limits():
    s = supervisor()
    answered = commands(feed(s, 0, 11))
    assert len(answered) == 11 and answered[0].eccentricity == 0.0  # the first: dt = 0
    # 10 ms at 0.1 m/s and 2 rad/s.
    assert answered[-1].eccentricity == pytest.approx(10 * 1e-3 * RATE)
    assert answered[-1].phase == pytest.approx(10 * 1e-3 * 2.0)
    assert (answered[-1].eccentricity_target, answered[-1].phase_target) == (E0, 0.4)
    assert all(c.mode == 'fixed' for c in answered)
    assert commands(feed(s, 11, 100))[-1].eccentricity == pytest.approx(E0)


def test_lookup_targets_the_table_at_the_speed_and_load():
    s = supervisor({'mode': 'lookup'}, TABLE)
    command = commands(feed(s, 0, 3, speed=2000 * RPM, load=0.5))[-1]
    # Bilinear: the mean of the four cells at the middle of the grid.
    assert command.eccentricity_target == pytest.approx((0.001 + 0.002 + 0.0005 + 0.001) / 4)
    assert command.phase_target == pytest.approx(0.1)
    assert command.mode == 'lookup' and command.eccentricity_trim == 0.0


def test_command_period_gates_the_answers_and_sets_the_step():
    s = supervisor({**FIXED, 'command_period': 0.01})
    decisions = feed(s, 0, 31)
    answered = [k for k, d in enumerate(decisions) if d.command is not None]
    assert answered == [0, 10, 20, 30]
    # Each answer is one period of the rate limit on from the one before.
    steps = [c.eccentricity for c in commands(decisions)]
    assert steps == pytest.approx([0.0, 0.01 * RATE, 0.02 * RATE, 0.03 * RATE])


def test_a_time_jump_back_is_answered_at_once_without_a_step():
    s = supervisor({**FIXED, 'command_period': 0.01})
    reached = commands(feed(s, 0, 21))[-1].eccentricity
    # The sim restarted: 5 ms is before the last command but answered, with dt = 0.
    decision = s.on_engine_state(5 * MS, 2000 * RPM, 1.0, 0.1, False)
    assert decision.command is not None and decision.command.eccentricity == pytest.approx(reached)
    assert s.on_engine_state(6 * MS, 2000 * RPM, 1.0, 0.1, False).command is None  # gated again


def test_mode_is_reported_once_a_second_of_sim_time():
    s = supervisor()
    decisions = feed(s, 0, 2500)
    reported = [k for k, d in enumerate(decisions) if d.reports]
    assert reported == [0, 1000, 2000]
    assert messages(decisions[1000:1001]) == [(Level.OK, 'mode fixed')]
    report = decisions[1000].reports[0]
    assert report.values == {'mode': 'fixed', 'stale': False, 'rejected_inputs': 0,
                             'eccentricity_m': f'{E0:.6g}', 'phase_rad': '0.4'}


# The takeover.
def test_the_first_command_waits_for_the_actuators_state_and_starts_from_it():
    s = supervisor()
    assert s.takeover_pending
    assert not commands(feed(s, 0, 20, publisher=True)) and s.held_inputs == 20
    decision = s.on_actuator_state(0.002, -0.3)
    assert [log.text for log in decision.logs] == [
        'took over the actuators at e = 0.002 m, phase -0.3 rad (20 engine states held for it)']
    assert s.taken_over and not s.takeover_pending
    answered = commands(feed(s, 20, 22, publisher=True))
    assert answered[0].eccentricity == pytest.approx(0.002)
    assert answered[0].phase == pytest.approx(-0.3)
    assert answered[1].eccentricity == pytest.approx(0.002 + 1e-3 * RATE)
    assert s.held_inputs == 20


def test_the_takeover_gives_up_after_its_wait():
    s = supervisor()
    wait_ms = round(TAKEOVER_WAIT * 1000)
    assert not commands(feed(s, 0, wait_ms + 1, publisher=True))  # wall - first == wait: waits
    decision = s.on_engine_state((wait_ms + 1) * MS, 2000 * RPM, 1.0, TAKEOVER_WAIT + 1e-3, True)
    assert decision.command is not None and decision.command.eccentricity == 0.0
    assert [(log.warning, log.text) for log in decision.logs] == [
        (True, 'no actuator_state within 2 s: starting from e = 0')]
    assert s.held_inputs == wait_ms + 1 and not s.takeover_pending
    # A late state of the actuators no longer moves the command.
    assert not s.on_actuator_state(0.002, 0.0).logs and s.shaper.eccentricity == 0.0


def test_without_a_publisher_of_the_actuators_state_the_first_input_is_answered():
    s = supervisor()
    decisions = feed(s, 0, 20, publisher=False)
    assert len(commands(decisions)) == 20 and s.held_inputs == 0
    assert commands(decisions)[0].eccentricity == 0.0 and not s.takeover_pending


def test_an_actuators_state_after_the_first_command_is_not_taken_over():
    s = supervisor()
    feed(s, 0, 3)
    decision = s.on_actuator_state(0.002, 0.1)
    assert not decision.logs and s.taken_over
    assert s.shaper.eccentricity == pytest.approx(2e-3 * RATE)


# The watchdog.
def running():
    """A supervisor in mode fixed whose last input came at 299 ms of sim time and 0.299 s of
    wall time, with the command at its target."""
    s = supervisor()
    feed(s, 0, 300)
    assert (s.shaper.eccentricity, s.shaper.phase) == (pytest.approx(E0), pytest.approx(0.4))
    return s


def test_nothing_is_stale_before_the_first_input():
    s = supervisor()
    assert s.on_tick(10 ** 9, 100.0).command is None


def test_stale_in_sim_time_only_after_the_wall_grace():
    s = running()
    late = 299 * MS + round(2 * TIMEOUT * 1e9)  # well past the timeout in sim time
    # The clock runs ahead of inputs still queued: within the grace in wall time, not stale.
    assert s.on_tick(late, 0.299 + WALL_GRACE / 2).command is None and not s.stale
    assert s.on_tick(299 * MS + round(TIMEOUT * 1e9), 0.299 + 2 * WALL_GRACE).command is None
    decision = s.on_tick(late, 0.299 + 2 * WALL_GRACE)
    assert decision.command.mode == 'fallback' and s.stale
    assert messages([decision]) == [(Level.WARN, 'engine_state stale: falling back to e = 0')]
    assert decision.reports[0].values['stale'] is True


def test_stale_in_wall_time_when_the_clock_stopped_too():
    s = running()
    now = 299 * MS  # the clock stopped with the last input
    assert s.on_tick(now, 0.299 + 0.9).command is None
    decision = s.on_tick(now, 0.299 + 1.01)  # past watchdog.wall_timeout = 1 s
    assert decision.command.mode == 'fallback'
    # No sim time passed: the ramp advances with the wall time since the last tick.
    assert decision.command.eccentricity == pytest.approx(E0 - FALLBACK * 0.11)


def test_the_fall_back_ramps_e_to_zero_at_its_rate_and_holds_the_phase():
    s = running()
    s.on_tick(300 * MS, 0.3)  # the watchdog's tick before the input stopped
    ticks = [s.on_tick((300 + 10 * k) * MS, 0.3 + 0.01 * k + 1.0) for k in range(1, 30)]
    falling = [t.command for t in ticks]
    assert all(c.mode == 'fallback' for c in falling)
    # 10 ms of sim time per tick at the fall-back rate, to zero and held there.
    for k, c in enumerate(falling, start=1):
        assert c.eccentricity == pytest.approx(max(E0 - FALLBACK * 0.01 * k, 0.0), abs=1e-15)
        assert c.phase == pytest.approx(0.4)
        assert (c.eccentricity_target, c.phase_target) == (0.0, c.phase)
    assert len(messages(ticks)) == 1  # the stale input is reported once


def test_the_command_resumes_from_where_the_fall_back_left_it():
    s = running()
    s.on_tick(300 * MS, 0.3)
    s.on_tick(400 * MS, 2.0)
    fallen = s.shaper.eccentricity
    assert fallen == pytest.approx(E0 - FALLBACK * 0.1)
    decision = s.on_engine_state(410 * MS, 2000 * RPM, 1.0, 2.01, False)
    assert messages([decision]) == [(Level.OK, 'engine_state back: mode fixed resumed')]
    assert not s.stale and decision.command.mode == 'fixed'
    assert decision.command.eccentricity == pytest.approx(fallen)  # dt = 0: no step
    next_command = s.on_engine_state(411 * MS, 2000 * RPM, 1.0, 2.011, False).command
    assert next_command.eccentricity == pytest.approx(fallen + 1e-3 * RATE)


def test_a_loaded_controller_with_inputs_arriving_is_not_stale():
    s = running()
    # Inputs keep arriving every ms of wall time while sim time has run far ahead.
    for k in range(300, 400):
        s.on_engine_state(k * MS, 2000 * RPM, 1.0, k * 1e-3, False)
        assert s.on_tick((k + 500) * MS, k * 1e-3 + 1e-4).command is None
