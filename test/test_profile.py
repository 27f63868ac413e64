import math

import pytest

from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.models.profile import Profile


def test_constant_ramp_and_step():
    constant = Profile.constant(2000.0, 0.5)
    assert constant.at(-1.0) == constant.at(100.0) == (pytest.approx(2000 * RPM), 0.5)
    ramp = Profile([0.0, 10.0], [1000.0, 3000.0], [1.0, 0.0])
    speed, load = ramp.at(2.5)
    assert speed == pytest.approx(1500 * RPM) and load == pytest.approx(0.75)
    assert ramp.at(20.0) == (pytest.approx(3000 * RPM), 0.0)
    step = Profile([0.0, 1.0, 1.0], [1000.0, 1000.0, 2000.0], [1.0, 1.0, 1.0])
    assert step.at(0.999)[0] == pytest.approx(1000 * RPM)
    assert step.at(1.0)[0] == pytest.approx(2000 * RPM)
    assert ramp.end_time == 10.0


@pytest.mark.parametrize('time, speed, load, field', [
    ([0.0, 1.0], [1000.0], [1.0, 1.0], 'profile'),
    ([1.0, 0.0], [1000.0, 1000.0], [1.0, 1.0], 'profile.time[1]'),
    ([0.0], [-5.0], [1.0], 'profile.speed_rpm[0]'),
    ([0.0], [1000.0], [1.5], 'profile.load[0]'),
    ([0.0], [math.nan], [1.0], 'profile.speed_rpm[0]'),
])
def test_bad_profiles_name_the_field(time, speed, load, field):
    with pytest.raises(InputError) as error:
        Profile(time, speed, load)
    assert error.value.field == field
