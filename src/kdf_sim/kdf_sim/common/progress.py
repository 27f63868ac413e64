"""Progress of a long job on stderr: a bar redrawn in place on a terminal, a line per
tenth of the work otherwise (logs, CI)."""
import sys
import time
from typing import TextIO


class Progress:
    """Progress of ``total`` (in ``unit``) under ``label`` on ``stream`` (stderr by default);
    silent unless ``enabled``."""

    def __init__(self, label: str, total: float, unit: str = '', stream: TextIO | None = None,
                 enabled: bool = True):
        self.label, self.total, self.unit = label, float(total), unit
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.started = time.monotonic()
        self.last_draw = 0.0
        self.last_tenth = -1

    def update(self, done: float, total: float | None = None) -> None:
        """Shows ``done`` of the total (which ``total`` replaces when given)."""
        if total is not None:
            self.total = float(total)
        if not self.enabled or self.total <= 0:
            return
        fraction = min(max(done / self.total, 0.0), 1.0)
        now = time.monotonic()
        if self.tty:
            if now - self.last_draw < 0.2 and fraction < 1.0:
                return
            self.last_draw = now
            bar = '#' * int(30 * fraction)
            self.stream.write(f'\r{self.label} [{bar:<30}] {100 * fraction:5.1f}% '
                              f'{done:g}/{self.total:g} {self.unit} {now - self.started:6.1f} s')
            self.stream.flush()
        else:
            tenth = int(10 * fraction)
            if tenth > self.last_tenth:
                self.last_tenth = tenth
                self.stream.write(f'{self.label}: {100 * fraction:3.0f}% ({done:g}/{self.total:g} '
                                  f'{self.unit}, {now - self.started:.1f} s)\n')
                self.stream.flush()

    def close(self) -> None:
        """Ends the bar's line on a terminal."""
        if self.enabled and self.tty:
            self.stream.write('\n')
            self.stream.flush()
