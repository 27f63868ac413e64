"""The start of a publishing node that waits for its subscribers: the gate opens once every
topic has enough of them, and a grace after that, since discovery runs both ways (a
publisher sees a subscriber before that subscriber has matched the publisher, and the first
messages of a start at once were lost)."""

GRACE = 0.5  # s of wall time after the subscribers are matched


class StartGate:
    """Opens once the topics have had ``subscribers`` subscribers each for ``grace`` s of
    wall time without a break, and stays open; with ``subscribers`` 0 it is open at once."""

    def __init__(self, subscribers: int, grace: float = GRACE):
        self.subscribers = subscribers
        self.grace = grace
        self.open = subscribers <= 0
        self.matched_at = None  # wall time (s) since which the subscribers have been there

    def update(self, fewest: int, now: float) -> bool:
        """Whether the gate is open at wall time ``now`` (s), with ``fewest`` the count of
        subscribers of the topic that has fewest."""
        if self.open:
            return True
        if fewest < self.subscribers:
            self.matched_at = None
            return False
        if self.matched_at is None:
            self.matched_at = now
        self.open = now - self.matched_at >= self.grace
        return self.open
