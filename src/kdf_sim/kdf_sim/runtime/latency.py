"""The loop latency sim -> controller -> sim, measured where the loop closes: the wall time
each sample went out, kept until the command that answers it (naming the sample's stamp)
comes back, and the latencies in a ring of fixed size."""
import numpy as np

WINDOW = 10_000  # samples awaiting their command at most
SAMPLES = 100_000  # latencies kept: the last 100 s at 1 kHz (0.8 MB)


class LatencyRing:
    """Latencies (s) of samples sent every ``interval_ns`` ns of sim time. At most ``window``
    samples await their answer (the oldest is dropped: no controller, or lost), and the last
    ``size`` latencies are kept (a growing list of floats grew the sim by 23 MB over a
    10-minute run)."""

    def __init__(self, interval_ns: int, window: int = WINDOW, size: int = SAMPLES):
        self.interval_ns = interval_ns
        self.window = window
        self._sent = {}  # stamp (ns) -> wall time (s) it went out
        self._ring = np.empty(size)
        self.answered = 0  # samples answered

    def sent(self, stamp_ns: int, wall: float) -> None:
        """The sample of sim time ``stamp_ns`` went out at wall time ``wall`` (s)."""
        self._sent[stamp_ns] = wall
        if len(self._sent) > self.window:
            del self._sent[next(iter(self._sent))]

    def answer(self, stamp_ns: int, wall: float) -> bool:
        """A command answering the sample ``stamp_ns`` arrived at wall time ``wall`` (s):
        its latency is kept if the sample awaited one (True)."""
        sent = self._sent.pop(stamp_ns, None)
        if sent is None:
            return False
        self._ring[self.answered % self._ring.size] = wall - sent
        self.answered += 1
        return True

    def latencies(self, skip_s: float = 0.5) -> np.ndarray:
        """The latencies kept (s), oldest first, without those of the first ``skip_s`` s of
        sim time if they are still kept."""
        n, ring = self.answered, self._ring
        if n <= ring.size:
            return ring[min(int(skip_s * 1e9 / self.interval_ns), n):n]
        start = n % ring.size
        return np.concatenate((ring[start:], ring[:start]))
