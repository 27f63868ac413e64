"""Which samples of the sim go out on which topic: the operating point (engine_state,
actuator_state, /clock) with every n-th one, at the rate the controller needs rather than at
the sample rate, the per-sample topics with every m-th one (decimated for the standard tools),
blocks of k samples (``kdf_sim.runtime.blocks``)."""
from kdf_sim.common.validation import InputError


def every_nth(publish_rate: float, rate: float, field: str) -> int:
    """n: every n-th sample at ``publish_rate`` (Hz) goes out at ``rate`` (Hz; 0 means
    every sample). InputError naming ``field`` unless the rate divides the publish rate."""
    rate = rate or publish_rate
    every = publish_rate / rate
    if rate > publish_rate or abs(every - round(every)) > 1e-9 * every:
        raise InputError(field, f'must divide publish_rate {publish_rate:g} Hz '
                                f'(every n-th sample), got {rate:g} Hz')
    return round(every)


def control_every(publish_rate: float, control_rate: float) -> int:
    """n: the operating point goes out with every n-th sample, at ``control_rate`` (Hz) of
    samples at ``publish_rate`` (Hz); ``control_rate`` 0 means with every sample. InputError
    unless it divides the publish rate."""
    return every_nth(publish_rate, control_rate, 'control_rate')


def samples_with_control(published: int, every: int) -> int:
    """How many of the first ``published`` samples (index 0, 1, ...) carried the operating
    point (or went out on a topic with every n-th sample): those of index 0, n, 2n ... with
    n = ``every``."""
    return -(-published // every)
