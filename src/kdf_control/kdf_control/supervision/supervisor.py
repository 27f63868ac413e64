"""The controller's decisions on plain numbers (its node only translates messages and
parameters): the command that answers an engine state in the chosen mode, gated by
``command_period`` of sim time; the takeover from where the actuators stand; the watchdog's
fall-back to e = 0 while the engine state is stale, and its resumption; the steps of the
adaptive trim from the order tracks. Sim time is integer ns, wall time monotonic seconds."""
from collections.abc import Sequence

from kdf_control.scheduling.lookup import Lookup
from kdf_control.supervision.decisions import NOTHING, Command, Decision, Level, Log, Report
from kdf_control.supervision.inputs import (
    actuator_state_problem,
    clock_problem,
    engine_state_problem,
    order_index,
    order_track_problem,
)
from kdf_control.supervision.parameters import MODES, adaptive_trim, command_shaper
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError

WATCHDOG_PERIOD = 0.01  # s of wall time between watchdog ticks
TAKEOVER_WAIT = 2.0  # s of wall time the first command waits at most for the actuators' state
WALL_GRACE = 2 * WATCHDOG_PERIOD  # s of wall time without input before sim-time staleness counts


class Supervisor:
    """The controller's state and decisions. ``parameters`` are the node's parameter values
    by name (``parameters.PARAMETERS``), ``lookup`` the table they give (or None), ``wall``
    the wall time at the start. InputError for parameters the controller cannot start with."""

    def __init__(self, parameters: dict, lookup: Lookup | None, wall: float) -> None:
        mode = parameters['mode']
        if mode not in MODES:
            raise InputError('mode', f'{mode!r} is not one of {sorted(MODES)}')
        if mode == 'lookup' and lookup is None:
            raise InputError('mode',
                             'lookup needs a table: set table_file or the table.* parameters')
        self.parameters = dict(parameters)
        self.lookup = lookup
        self.design = lookup.design if lookup else None
        self.shaper = command_shaper(parameters, lookup)
        self.trim = adaptive_trim(parameters, self.design)
        if parameters['trim.enabled'] and self.trim is None:
            raise InputError('trim.enabled',
                             'needs a table_file that records its design (kdf table writes one)')
        self.received_inputs = 0  # valid engine states
        self.rejected_inputs = 0
        self.rejected_tracks = 0
        self.rejected_clocks = 0  # /clock times not taken
        self.commands = 0  # commands decided, fall-back ones included
        self.held_inputs = 0  # engine states not answered while waiting for the actuators' state
        self.taken_over = False
        self.stale = False
        self.last_input_ns = None  # sim time of the last valid engine state
        self.last_input_wall = None
        self.last_load = 0.0
        self.last_command_ns = None
        self.first_input_wall = None
        self.last_tick_ns = None
        self.last_tick_wall = wall

    # Parameters.
    def refusal(self, parameters: dict) -> str | None:
        """Why the parameter values ``parameters`` (all of them, the new ones among them)
        cannot be set at run time, or None."""
        mode = parameters['mode']
        if mode not in MODES:
            return f'mode: {mode!r} is not one of {sorted(MODES)}'
        if mode == 'lookup' and self.lookup is None:
            return 'mode: lookup needs a table (table_file or table.*)'
        if parameters['trim.enabled'] and self.design is None:
            return 'trim.enabled: needs a table_file that records its design'
        try:
            command_shaper(parameters, self.lookup)
            adaptive_trim(parameters, self.design)
        except InputError as error:
            return str(error)
        return None

    def configure(self, parameters: dict) -> None:
        """Takes the parameter values ``parameters`` (checked by ``refusal``): a new shaper
        from the command reached, a new trim (from zero unless it stays enabled in mode
        lookup)."""
        self.shaper = command_shaper(parameters, self.lookup, self.shaper)
        self.trim = adaptive_trim(parameters, self.design, self.trim)
        self.parameters = dict(parameters)

    # Inputs.
    @property
    def takeover_pending(self) -> bool:
        """True until the actuators' state is taken over or the first command is decided: the
        actuator_state input is needed no more after."""
        return not (self.taken_over or self.commands)

    def on_engine_state(self, t_ns: int, speed: float, load: float, wall: float,
                        actuator_publisher: bool) -> Decision:
        """The answer to an engine state of ``speed`` (rad/s) and ``load`` (0 .. 1) stamped
        ``t_ns`` (sim time) and received at ``wall``; ``actuator_publisher``: a publisher of
        actuator_state is known (it matters only while ``takeover_pending``)."""
        problem = engine_state_problem(speed, load)
        if problem:
            self.rejected_inputs += 1
            return Decision(reports=(self._report(Level.ERROR, problem),))
        self.received_inputs += 1
        if self.last_input_ns is not None and t_ns < self.last_input_ns:
            self.last_command_ns = None  # sim time jumped back: the sim restarted
        self.last_input_ns, self.last_input_wall, self.last_load = t_ns, wall, load
        reports = ()
        if self.stale:
            self.stale = False
            mode = self.parameters['mode']
            reports = (self._report(Level.OK, f'engine_state back: mode {mode} resumed'),)
        period_ns = self.parameters['command_period'] * 1e9
        if self.last_command_ns is not None and t_ns - self.last_command_ns < period_ns:
            return Decision(reports=reports)
        holding, logs = self._awaiting_actuators(wall, actuator_publisher)
        if holding:
            self.held_inputs += 1
            return Decision(reports=reports)
        dt = (t_ns - self.last_command_ns) * 1e-9 if self.last_command_ns is not None else 0.0
        self.last_command_ns = t_ns
        command = self._command(dt, speed, load)
        if t_ns % 1_000_000_000 < max(1, round(dt * 1e9)):  # once per second of sim time
            reports += (self._report(Level.OK, f'mode {command.mode}'),)
        return Decision(command, reports, logs)

    def on_actuator_state(self, eccentricity: float, phase: float) -> Decision:
        """Takes over from the actuators' state, ``eccentricity`` (m) and ``phase`` (rad),
        if no command has gone out yet: the commands start from there (no step)."""
        if self.taken_over:
            return NOTHING
        problem = actuator_state_problem(eccentricity, phase)
        if problem:
            return Decision(reports=(self._report(Level.WARN, problem),))
        logs = ()
        if not self.commands:
            self.shaper.take_over(eccentricity, phase)
            logs = (Log(f'took over the actuators at e = {eccentricity:g} m, phase {phase:g} rad '
                        f'({self.held_inputs} engine states held for it)'),)
        self.taken_over = True
        return Decision(logs=logs)

    def on_order_track(self, signal: str, speed: float, orders: Sequence[float],
                       amplitudes: Sequence[float], phases: Sequence[float]) -> Decision:
        """A trim step per order track of ``signal`` at ``speed`` (rad/s), from its estimate
        at the main order (amplitude in the signal's unit, phase in rad), while the trim is
        enabled in mode lookup and the input is not stale."""
        p = self.parameters
        if not (p['trim.enabled'] and p['mode'] == 'lookup') or self.stale:
            return NOTHING
        if signal != p['trim.signal']:
            return NOTHING
        problem = order_track_problem(speed, orders, amplitudes, phases, self.trim.order)
        if problem:
            self.rejected_tracks += 1
            return Decision(reports=(self._report(Level.WARN, problem),))
        index = order_index(orders, self.trim.order)
        if index is not None:
            table = self.lookup.at(speed / RPM, self.last_load)
            if self.trim.update(speed, amplitudes[index], phases[index], *table) is None:
                self.rejected_tracks += 1
                return Decision(reports=(self._report(
                    Level.WARN, f'order_tracks rejected: order {self.trim.order:g} with '
                                f'amplitude {amplitudes[index]:g} at speed {speed:g} rad/s gives '
                                'no finite trim step; trims kept'),))
        return NOTHING

    def on_clock(self, sec: int) -> Decision:
        """The check of a /clock time whose seconds are ``sec``: NOTHING for one the node's
        clock may take, the report of one it must not take (a time before 0)."""
        problem = clock_problem(sec)
        if problem is None:
            return NOTHING
        self.rejected_clocks += 1
        return Decision(reports=(self._report(Level.WARN, problem),))

    def on_tick(self, now_ns: int, wall: float) -> Decision:
        """The watchdog every WATCHDOG_PERIOD at sim time ``now_ns`` and ``wall``: falls back
        to e = 0 while the engine state is stale (in sim time, or in wall time when the clock
        has stopped too); the ramp advances with sim time, else with wall time."""
        sim_dt = (now_ns - self.last_tick_ns) * 1e-9 if self.last_tick_ns is not None else 0.0
        wall_dt = wall - self.last_tick_wall
        self.last_tick_ns, self.last_tick_wall = now_ns, wall
        if self.last_input_ns is None:
            return NOTHING  # nothing to answer yet
        # Stale in sim time only if no input arrived for a while in wall time too: a controller
        # that is behind sees /clock run ahead of the inputs still queued for it.
        quiet = wall - self.last_input_wall
        timeout_ns = self.parameters['watchdog.timeout'] * 1e9
        stale_sim = now_ns - self.last_input_ns > timeout_ns and quiet > WALL_GRACE
        stale_wall = quiet > self.parameters['watchdog.wall_timeout']
        if not (stale_sim or stale_wall):
            return NOTHING
        reports = ()
        if not self.stale:
            self.stale = True
            self.last_command_ns = None
            reports = (self._report(Level.WARN, 'engine_state stale: falling back to e = 0'),)
        e, phase = self.shaper.fall_back(sim_dt if sim_dt > 0 else wall_dt)
        self.commands += 1
        return Decision(Command('fallback', e, phase, 0.0, phase), reports)

    def _awaiting_actuators(self, wall, actuator_publisher):
        """(True while the first command waits for the actuators' state, the log lines): a
        publisher of it is known, none has arrived (its subscription can match ~0.1 s after
        engine_state's), for at most TAKEOVER_WAIT of wall time."""
        if not self.takeover_pending:
            return False, ()
        if self.first_input_wall is None:
            self.first_input_wall = wall
        if not actuator_publisher:
            return False, ()  # no sim or rig reports them (a replayed bag): start from e = 0
        if wall - self.first_input_wall > TAKEOVER_WAIT:
            return False, (Log(f'no actuator_state within {TAKEOVER_WAIT:g} s: '
                               'starting from e = 0', warning=True),)
        return True, ()

    def _command(self, dt, speed, load):
        """The command in the chosen mode after ``dt`` s, at ``speed`` (rad/s) and ``load``."""
        p = self.parameters
        mode = p['mode']
        trims = (0.0, 0.0)
        if mode == 'fixed':
            target = (p['fixed.eccentricity'], p['fixed.phase'])
        elif mode == 'lookup':
            target = self.lookup.at(speed / RPM, load)
            if p['trim.enabled']:
                trims = (self.trim.eccentricity, self.trim.phase)
                target = (target[0] + trims[0], target[1] + trims[1])
        else:
            target = (0.0, self.shaper.phase)
        e, phase = self.shaper.update(dt, *target)
        self.commands += 1
        return Command(mode, e, phase, float(target[0]), float(target[1]), float(trims[0]),
                       float(trims[1]))

    def _report(self, level, message):
        return Report(level, message, {'mode': self.parameters['mode'], 'stale': self.stale,
                                       'rejected_inputs': self.rejected_inputs,
                                       'eccentricity_m': f'{self.shaper.eccentricity:.6g}',
                                       'phase_rad': f'{self.shaper.phase:.6g}'})
