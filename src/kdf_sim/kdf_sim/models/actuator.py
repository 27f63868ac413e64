"""Actuator of one mechanism setting (eccentricity or phase): first order with a rate
limit and end stops, the simplest model of a positioning drive."""
import math

from kdf_sim.common.validation import in_range, positive


class Actuator:
    """Follows a command with time constant ``time_constant`` (s), at most ``rate_limit``
    (units/s), within ``[low, high]``."""

    def __init__(self, name: str, low: float, high: float, rate_limit: float, time_constant: float,
                 initial: float = 0.0):
        self.name = name
        self.low = in_range(f'{name}.low', low)
        self.high = in_range(f'{name}.high', high, self.low)
        self.rate_limit = positive(f'{name}.rate_limit', rate_limit)
        self.time_constant = positive(f'{name}.time_constant', time_constant, 's')
        self.position = in_range(f'{name}.initial', initial, self.low, self.high)
        self.command = self.position
        self.rate = 0.0
        self.rate_limited = False

    def set_command(self, value: float) -> bool:
        """Takes a new command; values beyond the travel are held at the end stop. True if
        the command was held."""
        self.command = min(max(value, self.low), self.high)
        return self.command != value

    def step(self, dt: float) -> None:
        """Advances by ``dt`` seconds (exact for the first-order part, the rate limit applied
        to it)."""
        approach = 1.0 - math.exp(-dt / self.time_constant)
        target = self.position + (self.command - self.position) * approach
        move = target - self.position
        limit = self.rate_limit * dt
        self.rate_limited = abs(move) > limit
        move = max(-limit, min(limit, move))
        self.position += move
        self.rate = move / dt if dt > 0 else 0.0
