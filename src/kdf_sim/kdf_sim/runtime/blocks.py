"""The sim's samples made a chunk at a time and published in blocks: how long the next
chunk is, which of its samples go out on the per-sample topics, and the blocks of samples of
every channel that a chunk completes (pure Python on sample indices and arrays).

A chunk ends on the next sample with the operating point: the controller's answer to it is
in before the chunk after it is stepped, so that the loop keeps its rate and its latency
however many samples lie between two operating points."""
import numpy as np


class Schedule:
    """Sample index k (0 the initial state, then 1, 2 ...) carries the operating point when
    k is a multiple of ``control_every`` and goes out on the per-sample topics when it is one
    of ``sample_every``; the run ends with sample ``last`` (None: it does not end)."""

    def __init__(self, control_every: int, sample_every: int, last: int | None = None):
        self.control_every, self.sample_every, self.last = control_every, sample_every, last

    def chunk(self, done: int) -> int:
        """Samples of the chunk after sample ``done``: up to the next sample with the
        operating point, or to the last sample; 0 when the run is over."""
        following = (done // self.control_every + 1) * self.control_every
        if self.last is not None:
            following = min(following, self.last)
        return max(0, following - done)

    def per_sample(self, first: int, count: int) -> range:
        """The positions in a chunk of ``count`` samples from index ``first`` of those that go
        out on the per-sample topics."""
        return range(-first % self.sample_every, count, self.sample_every)

    def with_control(self, index: int) -> bool:
        """Whether sample ``index`` carries the operating point."""
        return index % self.control_every == 0


class BlockAssembler:
    """Gathers the samples of ``channels`` channels into blocks of ``size`` samples: the
    samples of a chunk go in (rows channels, a column per sample), and each block they
    complete comes out with the index of its first sample."""

    def __init__(self, channels: int, size: int):
        self.size = size
        self._buffer = np.empty((channels, size))
        self._filled = 0
        self._first = 0  # index of the buffer's first sample

    def add(self, samples: np.ndarray, first: int) -> list[tuple[int, np.ndarray]]:
        """Adds the samples of indices ``first``, ``first + 1`` ... (``first`` follows the
        samples added before; a sample gone missing would shift every later stamp); returns the
        blocks completed: (index of the first sample, channels x size array)."""
        if first != self._first + self._filled:
            raise ValueError(f'sample {first} follows {self._first + self._filled - 1}')
        done, taken, count = [], 0, samples.shape[1]
        while taken < count:
            room = min(self.size - self._filled, count - taken)
            self._buffer[:, self._filled:self._filled + room] = samples[:, taken:taken + room]
            self._filled += room
            taken += room
            if self._filled == self.size:
                done.append((self._first, self._buffer.copy()))
                self._first += self.size
                self._filled = 0
        return done

    def flush(self) -> tuple[int, np.ndarray] | None:
        """The samples added since the last block, as a shorter block (None if there are
        none): at the end of a run."""
        if not self._filled:
            return None
        block = (self._first, self._buffer[:, :self._filled].copy())
        self._first += self._filled
        self._filled = 0
        return block


def block_size(publish_rate: float, block_rate: float) -> int:
    """Samples a block at ``block_rate`` (Hz) of samples at ``publish_rate`` (Hz): the
    nearest whole number, at least 1 (the blocks then come at publish_rate / size)."""
    return max(1, round(publish_rate / block_rate))


def last_sample(duration: float, period_ns: int) -> int:
    """The index of the sample that ends a run of ``duration`` s: the first whose time,
    ``index * period_ns`` ns, is at or after it."""
    end_ns = duration * 1e9
    index = max(0, int(end_ns // period_ns) - 1)
    while index * period_ns < end_ns:
        index += 1
    return index
