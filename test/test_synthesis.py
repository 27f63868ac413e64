"""Parameter synthesis (eq. 8) and lookup tables."""
import math

import numpy as np
import pytest
import yaml

from kdf_control.scheduling.synthesis import (
    engine_demand,
    main_order_coefficient,
    mechanism_torque,
    period_angles,
    synthesise,
)
from kdf_control.scheduling.table import build_table, write_table
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.models.designs import I3_DESIGN, I4_DESIGN
from kdf_sim.models.engines import builtin_engine


@pytest.mark.parametrize('design', [I3_DESIGN, I4_DESIGN], ids=['i3', 'i4'])
def test_synthesis_recovers_eccentricity_and_phase_from_a_torque_the_mechanism_made(design):
    phi = period_angles(design)
    speed = 1800 * RPM
    period = 2 * math.pi / design.geometry.ratio
    for e, beta in ((0.0021, 0.4), (0.0007, -1.9), (0.0029, 2.0)):
        demand = mechanism_torque(design, e, beta, phi, speed)
        result = synthesise(design, phi, demand, speed,
                            start={'eccentricity': 0.0015, 'phase': 0.0})
        assert result.values['eccentricity'] == pytest.approx(e, rel=1e-7)
        wrapped = (beta + period / 2) % period - period / 2
        assert result.values['phase'] == pytest.approx(wrapped, abs=1e-7)
        assert result.relative_residual < 1e-8 and result.active_bounds == {}


def test_synthesis_recovers_geometry_and_inertia():
    phi = period_angles(I3_DESIGN)
    speed = 2200 * RPM
    truth = I3_DESIGN.with_parameters(crank_radius=0.074, rod_length=0.086, flywheel=0.09)
    demand = mechanism_torque(truth, 0.0018, 0.7, phi, speed)
    result = synthesise(I3_DESIGN, phi, demand, speed,
                        free={'crank_radius': (0.06, 0.09), 'rod_length': (0.07, 0.1),
                              'flywheel': (0.05, 0.12)},
                        start={'eccentricity': 0.0018, 'phase': 0.7})
    for name, value in (('crank_radius', 0.074), ('rod_length', 0.086), ('flywheel', 0.09)):
        assert result.values[name] == pytest.approx(value, rel=1e-5)
    assert result.relative_residual < 1e-6


def test_a_demand_beyond_the_travel_saturates_and_says_so():
    phi = period_angles(I3_DESIGN)
    speed = 800 * RPM
    engine = builtin_engine('i3_1l0_turbo')
    result = synthesise(I3_DESIGN, phi, engine_demand(engine, speed, 1.0, phi), speed)
    assert result.values['eccentricity'] == pytest.approx(I3_DESIGN.eccentricity_max)
    assert result.active_bounds == {'eccentricity': 'upper'}
    assert result.main_order_residual > 0.3  # not enough to compensate at this speed


def test_synthesis_compensates_the_engine_main_order_where_it_can():
    phi = period_angles(I3_DESIGN)
    engine = builtin_engine('i3_1l0_turbo')
    speed = 2500 * RPM
    demand = engine_demand(engine, speed, 1.0, phi)
    result = synthesise(I3_DESIGN, phi, demand, speed)
    assert result.active_bounds == {}
    assert result.main_order_residual < 0.05
    made = mechanism_torque(I3_DESIGN, result.values['eccentricity'], result.values['phase'], phi,
                            speed)
    assert abs(main_order_coefficient(made, phi, 1.5)) == pytest.approx(
        abs(main_order_coefficient(demand, phi, 1.5)), rel=0.05)


def test_bad_synthesis_input_is_named():
    phi = period_angles(I3_DESIGN)
    with pytest.raises(InputError, match='free.colour'):
        synthesise(I3_DESIGN, phi, np.zeros_like(phi), 100.0, free={'colour': (0, 1)})
    with pytest.raises(InputError, match='demand'):
        synthesise(I3_DESIGN, phi, np.zeros(3), 100.0)


def test_table_shape_saturation_and_file(tmp_path):
    speeds, loads = np.linspace(600, 4000, 8), np.linspace(0, 1, 5)
    table = build_table(I3_DESIGN, speeds, loads, points=240, workers=2)
    assert table.eccentricity.shape == table.phase.shape == (8, 5)
    assert (np.all(table.eccentricity >= 0)
            and np.all(table.eccentricity <= I3_DESIGN.eccentricity_max + 1e-12))
    # Saturated at low speed and high load, free at high speed; e grows with load, falls with
    # speed.
    assert table.saturated[0, -1] and not table.saturated[-1].any()
    assert np.all(np.diff(table.eccentricity[-1]) > 0)
    assert np.all(np.diff(table.eccentricity[:, -1]) <= 1e-12)
    assert np.all(table.main_order_residual[~table.saturated] < 0.1)
    serial = build_table(I3_DESIGN, speeds, loads, points=240, workers=1)
    assert (np.allclose(serial.eccentricity, table.eccentricity)
            and np.array_equal(serial.saturated, table.saturated))
    path = tmp_path / 'table.yaml'
    write_table(table, path)
    data = yaml.safe_load(path.read_text())
    assert (data['speed_rpm'] == pytest.approx(list(speeds))
            and data['load'] == pytest.approx(list(loads)))
    assert np.array(data['eccentricity']).shape == (8, 5)
    assert data['phase_period'] == pytest.approx(2 * math.pi / 1.5)
    assert data['geometry']['r_pg'] == 0.024 and data['eccentricity_max'] == 0.003
    with pytest.raises(InputError, match='speed_rpm'):
        build_table(I3_DESIGN, [1000, 900], loads)
