"""Operating profile of a run: speed and load as piecewise-linear functions of time.

A constant operating point is one breakpoint, a ramp two, a step two breakpoints at
the same time. Before the first and after the last breakpoint the end values hold."""
import bisect
from collections.abc import Iterable

from kdf_sim.common.config import check_sections, section
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError, finite, in_range

# Physical ranges: sim time from 0 to the longest run (s), the engine speeds of the models
# (rpm), and at most 10^5 breakpoints (a drive cycle at 10 Hz for almost three hours).
TIME = (0.0, 1e6)
SPEED_RPM = (1.0, 20000.0)
MAX_BREAKPOINTS = 100_000


class Profile:
    """Speed (rad/s) and load (fraction of full load) against time (s)."""

    def __init__(self, time: Iterable[float], speed_rpm: Iterable[float], load: Iterable[float]):
        time, speed_rpm, load = list(time), list(speed_rpm), list(load)
        if max(len(time), len(speed_rpm), len(load)) > MAX_BREAKPOINTS:
            raise InputError('profile', f'at most {MAX_BREAKPOINTS} breakpoints, got '
                                        f'{max(len(time), len(speed_rpm), len(load))}')
        if not (len(time) == len(speed_rpm) == len(load)) or not time:
            counts = f'{len(time)}, {len(speed_rpm)}, {len(load)}'
            raise InputError('profile', 'time, speed_rpm and load need the same number of entries '
                                        f'(at least 1), got {counts}')
        self.time = [in_range(f'profile.time[{i}]', t, *TIME, 's') for i, t in enumerate(time)]
        for i in range(1, len(self.time)):
            if self.time[i] < self.time[i - 1]:
                raise InputError(f'profile.time[{i}]', 'must not decrease, '
                                 f'got {self.time[i]:g} s after {self.time[i - 1]:g} s')
        self.speed = [in_range(f'profile.speed_rpm[{i}]', n, *SPEED_RPM, 'rpm') * RPM
                      for i, n in enumerate(speed_rpm)]
        self.load = [in_range(f'profile.load[{i}]', x, 0.0, 1.0) for i, x in enumerate(load)]

    @classmethod
    def constant(cls, speed_rpm: float, load: float) -> 'Profile':
        """One operating point held: ``speed_rpm`` (rpm) at ``load``."""
        return cls([0.0], [speed_rpm], [load])

    @property
    def end_time(self) -> float:
        """Time of the last breakpoint (s)."""
        return self.time[-1]

    def at(self, t: float) -> tuple[float, float]:
        """(speed in rad/s, load) at time ``t``."""
        return self._interpolate(self.speed, t), self._interpolate(self.load, t)

    def _interpolate(self, values, t):
        times = self.time
        if t <= times[0]:
            return values[0]
        if t >= times[-1]:
            return values[-1]
        i = bisect.bisect_right(times, t)
        t0, t1 = times[i - 1], times[i]
        if t1 == t0:
            return values[i]
        w = (t - t0) / (t1 - t0)
        return values[i - 1] + w * (values[i] - values[i - 1])


def scenario_from_config(config: dict) -> dict:
    """Sim parameter defaults from a config's ``run:`` section: ``profile: {time: [s],
    speed_rpm: [rpm], load: [0..1]}`` and ``duration`` (s, default: the profile's end)."""
    check_sections(config, {'run'})
    run = section(config, 'run', {'profile', 'duration'}, required=('profile',))
    keys = ('time', 'speed_rpm', 'load')
    profile = section(run, 'profile', set(keys), keys, 'run')
    try:
        checked = Profile(*(as_list(f'profile.{key}', profile[key]) for key in keys))
    except InputError as error:
        raise error.within('profile', 'run.profile') from None
    duration = in_range('run.duration', run.get('duration', checked.end_time), *TIME, 's',
                        low_open=True)
    return {'profile.time': checked.time, 'profile.speed_rpm': [w / RPM for w in checked.speed],
            'profile.load': checked.load, 'duration': duration}


def as_list(field: str, value: object) -> list[float]:
    """``value`` as a list of finite numbers (a single number as a list of one)."""
    values = value if isinstance(value, list) else [value]
    return [finite(f'{field}[{i}]', v) for i, v in enumerate(values)]
