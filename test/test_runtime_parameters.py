"""The sim's parameters as data and the simulation they configure (no ROS)."""
import math

import pytest

from kdf_sim.common.parameters import defaults_applied
from kdf_sim.common.validation import InputError
from kdf_sim.models.designs import I3_DESIGN
from kdf_sim.models.engine import HarmonicTorque
from kdf_sim.runtime.parameters import DEFAULT_TORQUE, PARAMETERS, build_simulation, resolved


def values(**changed):
    """The parameter values with the defaults, ``changed`` by name (dots as __)."""
    specs = defaults_applied(PARAMETERS, {k.replace('__', '.'): v for k, v in changed.items()})
    return {spec.name: spec.default for spec in specs}


def test_every_parameter_is_named_once_and_its_default_in_its_range():
    names = [spec.name for spec in PARAMETERS]
    assert len(names) == len(set(names))
    for spec in PARAMETERS:
        if spec.low is not None:
            assert spec.low <= spec.default <= spec.high, spec.name
    # Only the pace changes at run time: everything else shapes the model at the start.
    assert [spec.name for spec in PARAMETERS if not spec.read_only] == ['real_time_factor']


def test_arrays_from_ros_become_lists_and_a_scenario_file_replaces_the_profile(tmp_path):
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text('run:\n'
                        '  profile: {time: [0, 2], speed_rpm: [1000, 3000], load: [1, 0.5]}\n')
    given = values(scenario_file=str(scenario))
    given['torque.orders'] = (1.5, 3.0)  # as ROS may give an array
    p = resolved(given)
    assert p['torque.orders'] == [1.5, 3.0]
    assert p['profile.time'] == [0.0, 2.0]
    assert p['profile.speed_rpm'] == pytest.approx([1000, 3000])
    assert p['profile.load'] == [1.0, 0.5] and p['duration'] == 2.0  # the profile's end


def test_a_torque_of_unequal_arrays_is_refused():
    with pytest.raises(InputError, match='torque: orders, amplitudes and phases'):
        resolved(values(torque__phases=[0.0]))


def test_the_harmonic_engine_takes_the_torque_parameters():
    sim = build_simulation(resolved(values(engine='harmonic', device='smf', torque__mean=100.0)))
    engine = sim.engine
    assert isinstance(engine, HarmonicTorque)
    orders, amplitudes = DEFAULT_TORQUE['orders'], DEFAULT_TORQUE['amplitudes']
    # At angle 0 and full load every harmonic is at its peak (phases 0); half a period of
    # the main order later the main order is at its trough and the 3rd (twice the main) at
    # its peak again.
    assert engine.torque(0.0) == pytest.approx(100.0 + sum(amplitudes))
    trough = engine.torque(math.pi / orders[0])
    assert trough == pytest.approx(100.0 - amplitudes[0] + amplitudes[1])


def test_the_design_and_its_travel():
    sim = build_simulation(resolved(values()))
    assert sim.eccentricity.high == I3_DESIGN.eccentricity_max  # 0: the design's e_max
    assert (sim.phase.low, sim.phase.high) == (-math.pi, math.pi)
    sim = build_simulation(resolved(values(actuator__eccentricity_max=0.002, engine_gain=1.2)))
    assert sim.eccentricity.high == 0.002 and sim.model.excitation_gain == 1.2
    # An engine without a built-in design takes the default one.
    sim = build_simulation(resolved(values(engine='mendes2008_6cyl', device='smf')))
    assert sim.eccentricity.high == I3_DESIGN.eccentricity_max
