"""What the controller's supervisor decides, for its node to carry out: a command to publish,
diagnostics to report, lines to log."""
from dataclasses import dataclass
from enum import Enum


class Level(Enum):
    """Level of a diagnostic (those of diagnostic_msgs/DiagnosticStatus)."""

    OK = 'ok'
    WARN = 'warn'
    ERROR = 'error'


@dataclass(frozen=True, slots=True)
class Command:
    """An actuator command: ``mode`` one of ``parameters.MODES`` or ``'fallback'`` (the
    watchdog's ramp to e = 0); the shaped eccentricity (m) and phase (rad), the target they
    move to, and the trims in that target (0 without the trim)."""

    mode: str
    eccentricity: float
    phase: float
    eccentricity_target: float
    phase_target: float
    eccentricity_trim: float = 0.0
    phase_trim: float = 0.0


@dataclass(frozen=True, slots=True)
class Report:
    """A diagnostic: its level, its line, and the controller's state when it was decided
    (``mode``, ``stale``, ``rejected_inputs``, ``eccentricity_m``, ``phase_rad``)."""

    level: Level
    message: str
    values: dict


@dataclass(frozen=True, slots=True)
class Log:
    """A line for the node's log, a warning or information."""

    text: str
    warning: bool = False


@dataclass(frozen=True, slots=True)
class Decision:
    """What to do about one input or watchdog tick: at most one command, and the reports and
    log lines in their order."""

    command: Command | None = None
    reports: tuple[Report, ...] = ()
    logs: tuple[Log, ...] = ()


NOTHING = Decision()
