"""The controller's supervisor without ROS: each rejected input with its line, the gating of
the adaptive trim, and its parameters (the checks at start and on set, the effects of a set)."""
import math
from pathlib import Path

import pytest

from kdf_control.scheduling.lookup import Lookup
from kdf_control.supervision.decisions import Level
from kdf_control.supervision.parameters import PARAMETERS, parameter_lookup
from kdf_control.supervision.supervisor import Supervisor
from kdf_control.supervision.trim import Trim
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.models.designs import I3_DESIGN

MS = 1_000_000  # ns
SIGNAL = 'joint_states/crankshaft/velocity'
README = Path(__file__).resolve().parents[1] / 'README.md'


def values(changes=None):
    """The controller's parameter values: the defaults with ``changes``."""
    return {**{spec.name: spec.default for spec in PARAMETERS}, **(changes or {})}


def table(design=I3_DESIGN):
    """A table over 1000 .. 3000 rpm and loads 0 .. 1 that records ``design``."""
    lookup = Lookup([1000.0, 3000.0], [0.0, 1.0], [[0.001, 0.002], [0.0005, 0.001]],
                    [[0.1, 0.2], [0.1, 0.2]], 0.003, 2 * math.pi / 1.5)
    lookup.design = design
    return lookup


def trimming(changes=None):
    """A supervisor in mode lookup with the trim on, after one engine state at half load."""
    s = Supervisor(values({'mode': 'lookup', 'trim.enabled': True, **(changes or {})}), table(),
                   wall=0.0)
    s.on_engine_state(0, 2000 * RPM, 0.5, 0.0, False)
    return s


@pytest.mark.parametrize('speed, load, message', [
    (math.nan, 1.0, 'engine_state rejected: speed nan rad/s and load 1.0 must be finite'),
    (200.0, math.inf, 'engine_state rejected: speed 200.0 rad/s and load inf must be finite'),
    (3000.0, 1.0, 'engine_state rejected: speed 3000 rad/s must be in [0, 2094] and load 1 in '
                  '[0, 1]'),
    (-10.0, 0.5, 'engine_state rejected: speed -10 rad/s must be in [0, 2094] and load 0.5 in '
                 '[0, 1]'),
    (200.0, 100.0, 'engine_state rejected: speed 200 rad/s must be in [0, 2094] and load 100 in '
                   '[0, 1]'),
], ids=['speed NaN', 'load inf', 'rpm as rad/s', 'speed negative', 'load in percent'])
def test_a_bad_engine_state_is_rejected_with_its_line_and_not_answered(speed, load, message):
    s = Supervisor(values({'mode': 'fixed'}), None, wall=0.0)
    decision = s.on_engine_state(MS, speed, load, 0.0, False)
    assert decision.command is None
    assert [(r.level, r.message) for r in decision.reports] == [(Level.ERROR, message)]
    assert decision.reports[0].values['rejected_inputs'] == 1
    assert (s.rejected_inputs, s.received_inputs, s.last_input_ns) == (1, 0, None)
    assert s.on_tick(10 ** 9, 10.0).command is None  # nothing valid to fall back from


def test_engine_states_at_the_edges_are_answered():
    s = Supervisor(values(), None, wall=0.0)
    for speed, load in ((20000 * RPM, 1.0 + 1e-10), (0.0, -1e-10)):
        assert s.on_engine_state(MS, speed, load, 0.0, False).command is not None
    assert s.rejected_inputs == 0


@pytest.mark.parametrize('e, phase', [(math.nan, 0.0), (0.002, math.inf), (-0.001, 0.0),
                                      (3.0, 0.0), (0.002, 10.0)])
def test_a_malformed_actuators_state_is_not_taken_over(e, phase):
    s = Supervisor(values(), None, wall=0.0)
    decision = s.on_actuator_state(e, phase)
    assert [(r.level, r.message) for r in decision.reports] == [
        (Level.WARN, f'actuator_state rejected: eccentricity {e!r} m must be in [0, 1] and phase '
                     f'{phase!r} rad in [-pi, pi]; not taken over')]
    assert not s.taken_over and s.shaper.eccentricity == 0.0
    s.on_actuator_state(0.001, math.pi + 1e-10)  # a valid one after it (pi, rounded)
    assert s.taken_over and s.shaper.eccentricity == pytest.approx(0.001)


@pytest.mark.parametrize('speed, orders, amplitudes, phases, message', [
    (200.0, [3.0, 1.5], [1.0], [0.0], 'order_tracks rejected: 2 orders, 1 amplitudes and '
                                      '1 phases'),
    (math.nan, [1.5], [1.0], [0.0], 'order_tracks rejected: speed nan rad/s must be finite and '
                                    'positive'),
    (0.0, [1.5], [1.0], [0.0], 'order_tracks rejected: speed 0.0 rad/s must be finite and '
                               'positive'),
    (200.0, [1.5], [math.nan], [0.0], 'order_tracks rejected: order 1.5 with amplitude nan and '
                                      'phase 0.0'),
], ids=['arrays differ', 'speed NaN', 'speed zero', 'amplitude NaN'])
def test_a_malformed_order_track_is_rejected_and_not_trimmed(speed, orders, amplitudes, phases,
                                                            message):
    s = trimming()
    decision = s.on_order_track(SIGNAL, speed, orders, amplitudes, phases)
    assert [(r.level, r.message) for r in decision.reports] == [(Level.WARN, message)]
    assert s.rejected_tracks == 1 and (s.trim.eccentricity, s.trim.phase) == (0.0, 0.0)


def test_a_track_without_the_main_order_is_neither_rejected_nor_trimmed():
    s = trimming()
    for orders, amplitudes in (([], []), ([3.0], [math.nan])):
        assert not s.on_order_track(SIGNAL, 200.0, orders, amplitudes, [0.0] * len(orders)).reports
    assert s.rejected_tracks == 0 and (s.trim.eccentricity, s.trim.phase) == (0.0, 0.0)


def test_the_trim_steps_around_the_table_at_the_last_load():
    s = trimming()
    s.on_order_track(SIGNAL, 2000 * RPM, [3.0, 1.5], [0.1, 0.2], [0.0, 0.5])
    expected = Trim(I3_DESIGN, 0.155, 0.3, 0.0005, 0.2)
    expected.update(2000 * RPM, 0.2, 0.5, *table().at(2000.0, 0.5))
    assert (s.trim.eccentricity, s.trim.phase) == (expected.eccentricity, expected.phase)
    assert s.trim.eccentricity != 0.0
    # The next command's target is the table's plus the trims, which it carries.
    command = s.on_engine_state(MS, 2000 * RPM, 0.5, 1e-3, False).command
    e, phase = table().at(2000.0, 0.5)
    assert command.eccentricity_target == pytest.approx(e + s.trim.eccentricity)
    assert command.phase_target == pytest.approx(phase + s.trim.phase)
    assert (command.eccentricity_trim, command.phase_trim) == (s.trim.eccentricity, s.trim.phase)


@pytest.mark.parametrize('changes, signal, stale', [
    ({'trim.enabled': False}, SIGNAL, False), ({'mode': 'fixed'}, SIGNAL, False),
    ({}, 'joint_states/flywheel/velocity', False), ({}, SIGNAL, True)],
    ids=['trim off', 'mode fixed', 'another signal', 'input stale'])
def test_the_trim_works_only_enabled_in_lookup_on_its_signal_with_fresh_input(changes, signal,
                                                                              stale):
    s = trimming(changes)
    if stale:
        s.on_tick(10 ** 9, 5.0)
    s.on_order_track(signal, 2000 * RPM, [1.5], [0.2], [0.5])
    assert (s.trim.eccentricity, s.trim.phase) == (0.0, 0.0)
    command = s.on_engine_state(2 * 10 ** 9, 2000 * RPM, 0.5, 5.0, False).command
    assert (command.eccentricity_trim, command.phase_trim) == (0.0, 0.0)


# Parameters.
@pytest.mark.parametrize('changes, lookup, message', [
    ({'mode': 'turbo'}, None, "mode: 'turbo' is not one of ['fixed', 'lookup', 'off']"),
    ({'mode': 'lookup'}, None, 'mode: lookup needs a table: set table_file or the table.* '
                               'parameters'),
    ({'trim.enabled': True}, None, 'trim.enabled: needs a table_file that records its design '
                                   '(kdf table writes one)'),
    ({'mode': 'lookup', 'trim.enabled': True}, table(None),
     'trim.enabled: needs a table_file that records its design (kdf table writes one)'),
    ({'limits.eccentricity_rate': 0.0}, None,
     'limits.eccentricity_rate: must be in (0, inf) m/s, got 0 m/s'),
    ({'trim.gain': 0.0}, table(), 'trim.gain: must be in (0, 1], got 0'),
])
def test_parameters_the_controller_cannot_start_with_are_named(changes, lookup, message):
    with pytest.raises(InputError) as error:
        Supervisor(values(changes), lookup, wall=0.0)
    assert str(error.value) == message


@pytest.mark.parametrize('changes, lookup, reason', [
    ({'mode': 'turbo'}, None, "mode: 'turbo' is not one of ['fixed', 'lookup', 'off']"),
    ({'mode': 'lookup'}, None, 'mode: lookup needs a table (table_file or table.*)'),
    ({'trim.enabled': True}, table(None),
     'trim.enabled: needs a table_file that records its design'),
    ({'limits.eccentricity_rate': -1.0}, None,
     'limits.eccentricity_rate: must be in (0, inf) m/s, got -1 m/s'),
    ({'trim.max_phase': 4.0}, table(), 'trim.max_phase: must be in [0, 3.14159] rad, got 4 rad'),
    ({'mode': 'lookup', 'trim.enabled': True}, table(), None),
])
def test_a_parameter_set_is_refused_with_its_reason_and_changes_nothing(changes, lookup, reason):
    s = Supervisor(values(), lookup, wall=0.0)
    shaper, trim = s.shaper, s.trim
    assert s.refusal(values(changes)) == reason
    assert (s.shaper, s.trim, s.parameters) == (shaper, trim, values())


def test_a_new_shaper_goes_on_from_the_command_within_its_travel():
    s = Supervisor(values({'mode': 'fixed', 'fixed.eccentricity': 0.003, 'fixed.phase': 0.4,
                           'limits.eccentricity_rate': 0.1}), None, wall=0.0)
    for k in range(300):
        s.on_engine_state(k * MS, 2000 * RPM, 1.0, k * 1e-3, False)
    changed = values({'mode': 'fixed', 'fixed.eccentricity': 0.003, 'fixed.phase': 0.4,
                      'limits.eccentricity_max': 0.002, 'limits.eccentricity_rate': 0.1,
                      'limits.phase_rate': 0.5})
    s.configure(changed)
    assert s.shaper.eccentricity == 0.002 and s.shaper.phase == pytest.approx(0.4)
    assert s.shaper.phase_rate == 0.5 and s.parameters == changed
    s.configure(values({'mode': 'fixed', 'fixed.phase': 0.0, 'limits.phase_rate': 0.5}))
    command = s.on_engine_state(300 * MS, 2000 * RPM, 1.0, 0.3, False).command
    assert command.phase == pytest.approx(0.4 - 1e-3 * 0.5)  # the new rate limit in force


@pytest.mark.parametrize('changes, kept', [({}, True), ({'trim.max_eccentricity': 1e-4}, True),
                                           ({'trim.enabled': False}, False),
                                           ({'mode': 'fixed'}, False)])
def test_a_new_trim_keeps_its_trims_only_while_it_stays_enabled_in_lookup(changes, kept):
    s = trimming()
    s.trim.eccentricity, s.trim.phase = 3e-4, -0.1
    s.configure(values({'mode': 'lookup', 'trim.enabled': True, **changes}))
    authority = s.trim.max_eccentricity
    expected = (min(3e-4, authority), -0.1) if kept else (0.0, 0.0)
    assert (s.trim.eccentricity, s.trim.phase) == expected


def test_the_table_parameters_give_a_lookup_or_none():
    assert parameter_lookup(values()) is None
    lookup = parameter_lookup(values({'table.speed_rpm': [1000.0, 3000.0],
                                      'table.load': [0.0, 1.0],
                                      'table.eccentricity': [0.001, 0.002, 0.0005, 0.001],
                                      'table.phase': [0.1, 0.2, 0.1, 0.2],
                                      'table.eccentricity_max': 0.003,
                                      'table.phase_period': 2 * math.pi / 1.5}))
    assert lookup.at(2000.0, 0.5) == pytest.approx(table().at(2000.0, 0.5))
    assert lookup.design is None  # flat parameters record no design: no trim


def test_the_parameter_specs_are_consistent_and_documented():
    names = [spec.name for spec in PARAMETERS]
    assert len(set(names)) == len(names)
    for spec in PARAMETERS:
        if spec.low is not None:
            assert spec.low <= spec.default <= spec.high, spec.name
    read_only = {spec.name for spec in PARAMETERS if spec.read_only}
    assert read_only == {'trim.signal', 'table_file', 'table.speed_rpm', 'table.load',
                         'table.eccentricity', 'table.phase', 'table.eccentricity_max',
                         'table.phase_period'}
    readme = README.read_text(encoding='utf-8')
    assert all(f'`{name}`' in readme for name in names)
