import math

import pytest

from kdf_sim.common.validation import InputError, finite, in_range, positive


def test_in_range_accepts_and_converts():
    assert in_range('x', '2.5', 0, 3) == 2.5
    assert positive('x', 1) == 1.0


@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf, 'abc', None, True, [1.0]])
def test_non_numbers_are_rejected_naming_the_field(value):
    with pytest.raises(InputError) as error:
        finite('transfer.inertia', value)
    assert str(error.value).startswith('transfer.inertia: ')
    assert error.value.field == 'transfer.inertia'


def test_range_message_names_field_range_and_unit():
    with pytest.raises(InputError) as error:
        in_range('speed_rpm', 50000, 0.0, 20000.0, 'rpm', low_open=True)
    assert str(error.value) == 'speed_rpm: must be in (0, 20000] rpm, got 50000 rpm'
    with pytest.raises(InputError, match=r'inertia: must be in \(0, inf\)'):
        positive('inertia', 0.0)


def test_within_moves_the_field_to_where_it_sits_in_a_file():
    error = InputError('torque.harmonics[0].order', 'must be a number')
    assert (str(error.within('torque', 'transfer.torque'))
            == 'transfer.torque.harmonics[0].order: must be a number')
    assert str(InputError('inertia', 'bad').within('', 'transfer')) == 'transfer.inertia: bad'
    assert InputError('torques', 'x').within('torque', 'a').field == 'a.torques'
