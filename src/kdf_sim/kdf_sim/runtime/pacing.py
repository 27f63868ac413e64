"""Pacing of the sim on the wall clock: how many samples are due now at a real-time factor,
counted from an anchor that restarts when the factor changes."""

MAX_STEPS_PER_CALLBACK = 200  # samples per timer callback when paced and behind


class Pacer:
    """Samples of ``period`` (s of sim time) at ``real_time_factor`` sim seconds per wall
    second; a factor of 0 is as fast as possible: one sample per call, the graph in lockstep
    in one process. Wall times are in s of a steady clock."""

    def __init__(self, period: float, real_time_factor: float, now: float,
                 max_due: int = MAX_STEPS_PER_CALLBACK):
        self.period = period
        self.max_due = max_due
        self.real_time_factor = real_time_factor
        self.restart(now, 0)

    def restart(self, now: float, steps: int) -> None:
        """Counts from here: ``steps`` samples done at wall time ``now``."""
        self.wall0, self.steps0 = now, steps

    def set_factor(self, real_time_factor: float, now: float, steps: int) -> None:
        """A new real-time factor from ``steps`` samples done at wall time ``now`` on."""
        self.real_time_factor = real_time_factor
        self.restart(now, steps)

    @property
    def timer_period(self) -> float:
        """Wall time between callbacks (s): one sample's worth, 0 when unpaced."""
        if self.real_time_factor == 0.0:
            return 0.0
        return self.period / self.real_time_factor

    def due(self, now: float, steps: int) -> int:
        """Samples to make at wall time ``now`` with ``steps`` done: those the wall time
        since the anchor asks for, at most ``max_due`` (a sim that is behind catches up over
        several callbacks and the executor stays responsive)."""
        if self.real_time_factor == 0.0:
            return 1
        elapsed_sim = (now - self.wall0) * self.real_time_factor
        return max(0, min(self.max_due, self.steps0 + int(elapsed_sim / self.period) - steps))
