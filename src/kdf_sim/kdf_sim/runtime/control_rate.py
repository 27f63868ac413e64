"""Which samples of the sim carry the operating point (engine_state, actuator_state, /clock):
every n-th one, at the rate the controller needs rather than at the sample rate."""
from kdf_sim.common.validation import InputError


def control_every(publish_rate: float, control_rate: float) -> int:
    """n: the operating point goes out with every n-th sample, at ``control_rate`` (Hz) of
    samples at ``publish_rate`` (Hz); ``control_rate`` 0 means with every sample. InputError
    unless it divides the publish rate."""
    control_rate = control_rate or publish_rate
    every = publish_rate / control_rate
    if control_rate > publish_rate or abs(every - round(every)) > 1e-9 * every:
        raise InputError('control_rate', f'must divide publish_rate {publish_rate:g} Hz '
                                         f'(every n-th sample), got {control_rate:g} Hz')
    return round(every)


def samples_with_control(published: int, every: int) -> int:
    """How many of the first ``published`` samples (index 0, 1, ...) carried the operating
    point: those of index 0, n, 2n ... with n = ``every``."""
    return -(-published // every)
