"""The controller's lookup: bilinear, phase on its circle, clamped, validated."""
import math

import numpy as np
import pytest

from kdf_control.scheduling.lookup import Lookup
from kdf_control.scheduling.table import build_table, write_table
from kdf_sim.common.validation import InputError
from kdf_sim.models.designs import I3_DESIGN

SPEED = [1000.0, 2000.0, 3000.0]
LOAD = [0.0, 1.0]
E = [[0.001, 0.003], [0.0005, 0.002], [0.0002, 0.001]]


def lookup(phase=None, period=2 * math.pi):
    return Lookup(SPEED, LOAD, E, phase or [[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]], 0.003, period)


def test_bilinear_at_nodes_and_between_and_clamped_outside():
    t = lookup()
    assert t.at(2000, 1.0) == pytest.approx((0.002, 0.4))
    e, phase = t.at(1500, 0.5)
    assert e == pytest.approx(np.mean([0.001, 0.003, 0.0005, 0.002]))
    assert phase == pytest.approx(0.25, abs=1e-3)  # the circular mean of nearby phases is the mean
    assert t.at(100, -1.0) == pytest.approx((0.001, 0.1))
    assert t.at(9000, 5.0) == pytest.approx((0.001, 0.6))


def test_phase_is_interpolated_on_its_circle():
    period = 2 * math.pi / 1.5
    # Phases just either side of the wrap: the mean lies at the wrap, not half a period away.
    t = lookup([[period / 2 - 0.1, period / 2 - 0.1], [-period / 2 + 0.1, -period / 2 + 0.1],
                [0.0, 0.0]], period)
    _, phase = t.at(1500, 0.0)
    assert abs(abs(phase) - period / 2) < 1e-9


def test_the_file_of_kdf_table_round_trips(tmp_path):
    table = build_table(I3_DESIGN, np.linspace(1000, 3000, 4), [0.0, 0.5, 1.0], points=120,
                        workers=1)
    path = tmp_path / 't.yaml'
    write_table(table, path)
    t = Lookup.from_file(path)
    assert t.at(table.speed_rpm[1], 0.5) == pytest.approx((table.eccentricity[1, 1],
                                                          table.phase[1, 1]))
    flat = Lookup.from_flat(table.speed_rpm.tolist(), [0.0, 0.5, 1.0],
                            table.eccentricity.ravel().tolist(), table.phase.ravel().tolist(),
                            0.003, table.phase_period)
    assert flat.at(2100, 0.7) == pytest.approx(t.at(2100, 0.7))


@pytest.mark.parametrize('change, field', [
    (dict(speed_rpm=[2000.0, 1000.0, 3000.0]), 'table.speed_rpm'),
    (dict(load=[0.0]), 'table.load'),
    (dict(eccentricity=[[0.001, 0.003], [0.0005, math.nan], [0.0002, 0.001]]),
     'table.eccentricity[1][1]'),
    (dict(eccentricity=[[0.001, 0.004], [0.0005, 0.002], [0.0002, 0.001]]),
     'table.eccentricity[0][1]'),
    (dict(eccentricity=[[0.001, 0.003], [0.0005, 0.002]]), 'table.eccentricity'),
])
def test_bad_tables_name_the_field(change, field):
    args = dict(speed_rpm=SPEED, load=LOAD, eccentricity=E, phase=[[0.0] * 2] * 3,
                eccentricity_max=0.003)
    args.update(change)
    with pytest.raises(InputError) as error:
        Lookup(**args)
    assert error.value.field == field
    with pytest.raises(InputError, match='table.phase: needs 3 x 2 = 6'):
        Lookup.from_flat(SPEED, LOAD, [0.0] * 6, [0.0] * 5, 0.003, 1.0)


def test_full_compensation_speed_is_the_first_speed_below_the_travel():
    # e saturated at e_max up to 1500 rpm at full load, at 1000 rpm at half load.
    lookup = Lookup([1000.0, 1500.0, 2000.0], [0.5, 1.0],
                    [[0.002, 0.003], [0.0015, 0.003], [0.001, 0.002]],
                    [[0.0, 0.0]] * 3, 0.003)
    assert lookup.full_compensation_speed(1.0) == 2000.0
    assert lookup.full_compensation_speed(0.5) == 1000.0
    assert Lookup([1000.0, 2000.0], [0.0, 1.0], [[0.003] * 2] * 2, [[0.0] * 2] * 2, 0.003) \
        .full_compensation_speed(1.0) is None
