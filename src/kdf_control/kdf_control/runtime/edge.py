"""The controller's standard interfaces at the rig's edge, beside kdf's own messages.

Inputs: the speed from the velocity of one joint of a ``sensor_msgs/JointState`` (topic
``joint_states``) or from a ``std_msgs/Float64`` (topic ``speed``, rad/s), the load from a
``std_msgs/Float64`` (topic ``load``, 0..1), or either from ``kdf_msgs/EngineState``.
Outputs: kdf's ``ActuatorCommand`` and/or the commands of a ros2_control forward command
controller: a ``std_msgs/Float64MultiArray`` on ``<controller>/commands`` whose data (m, rad)
follow that controller's joints. Topic names are relative, remapped as in any ROS program.
What a message brings is checked here; what the controller answers is the supervisor's."""
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from kdf_control.supervision.inputs import engine_state_problem
from kdf_sim.common.parameters import ParameterSpec
from kdf_sim.common.validation import InputError, shown

SPEED_SOURCES = ('engine_state', 'joint_state', 'float64')
LOAD_SOURCES = ('engine_state', 'float64')
# The topic of each input (relative names).
ENGINE_STATE, JOINT_STATES, SPEED, LOAD = 'engine_state', 'joint_states', 'speed', 'load'
REPORT_PERIOD_NS = 1_000_000_000  # each kind of rejected input is reported at most this often
CONTROLLER_NAME = re.compile(r'/?[A-Za-z_][A-Za-z0-9_]*(?:/[A-Za-z_][A-Za-z0-9_]*)*')

PARAMETERS = [
    ParameterSpec('speed.source', 'engine_state',
                  'Where the speed comes from: engine_state (kdf_msgs/EngineState), joint_state '
                  '(the velocity of speed.joint in sensor_msgs/JointState on joint_states) or '
                  'float64 (std_msgs/Float64 on speed, rad/s)', read_only=True),
    ParameterSpec('speed.joint', 'crankshaft',
                  'The joint of joint_states whose velocity is the speed (speed.source '
                  'joint_state)', read_only=True),
    ParameterSpec('load.source', 'engine_state',
                  'Where the load comes from: engine_state, or float64 (std_msgs/Float64 on '
                  'load, 0..1)', read_only=True),
    ParameterSpec('commands.actuator_command', True,
                  "Publish kdf's kdf_msgs/ActuatorCommand on actuator_command", read_only=True),
    ParameterSpec('commands.controller', '',
                  'A ros2_control forward command controller: std_msgs/Float64MultiArray on '
                  '<controller>/commands; empty = none', read_only=True),
    ParameterSpec('commands.joints', ['kdf_eccentricity', 'kdf_phase'],
                  "The forward command controller's joints in its order (its joints parameter)",
                  read_only=True),
    ParameterSpec('commands.eccentricity_joint', 'kdf_eccentricity',
                  'The joint of commands.joints that sets the eccentricity (m)', read_only=True),
    ParameterSpec('commands.phase_joint', 'kdf_phase',
                  'The joint of commands.joints that sets the phase (rad)', read_only=True),
]


@dataclass(frozen=True, slots=True)
class EdgeConfig:
    """What the edge parameters choose: the sources of speed and load, the joint whose
    velocity is the speed, the outputs, and for each joint of the forward command controller
    (in its order) whether it takes the eccentricity (0) or the phase (1)."""

    speed_source: str
    speed_joint: str
    load_source: str
    actuator_command: bool
    controller: str
    order: tuple[int, ...]
    eccentricity_joint: str
    phase_joint: str

    @property
    def commands_topic(self) -> str | None:
        """The forward command controller's topic, None without one."""
        return f'{self.controller}/commands' if self.controller else None

    @property
    def takes_engine_state(self) -> bool:
        """Whether speed or load comes from kdf's engine_state."""
        return ENGINE_STATE in (self.speed_source, self.load_source)


def _one_of(field: str, value: str, allowed: Sequence[str]) -> str:
    if value not in allowed:
        raise InputError(field, f'{shown(value)} is not one of {", ".join(allowed)}')
    return value


def edge_config(values: Mapping) -> EdgeConfig:
    """The EdgeConfig of the parameter ``values`` (by name); InputError naming the parameter
    for one the controller cannot start with."""
    speed = _one_of('speed.source', values['speed.source'], SPEED_SOURCES)
    load = _one_of('load.source', values['load.source'], LOAD_SOURCES)
    if not values['speed.joint'].strip():
        raise InputError('speed.joint', 'must name a joint, got an empty name')
    controller = values['commands.controller']
    if controller and (not CONTROLLER_NAME.fullmatch(controller) or controller == '/'):
        raise InputError('commands.controller',
                         f'{shown(controller)} is not a ROS name (letters, digits, _ and /)')
    if not (controller or values['commands.actuator_command']):
        raise InputError('commands.controller', 'no output for the commands: name a forward '
                                                'command controller or keep '
                                                'commands.actuator_command true')
    joints = list(values['commands.joints'])
    named = (values['commands.eccentricity_joint'], values['commands.phase_joint'])
    if named[0] == named[1] or sorted(joints) != sorted(named):
        raise InputError('commands.joints', f'must list commands.eccentricity_joint '
                                            f'{shown(named[0])} and commands.phase_joint '
                                            f'{shown(named[1])} once each, got {shown(joints)}')
    return EdgeConfig(speed, values['speed.joint'], load,
                      bool(values['commands.actuator_command']), controller,
                      tuple(named.index(j) for j in joints), *named)


def command_data(config: EdgeConfig, eccentricity: float, phase: float) -> list[float]:
    """The data of a forward command controller's command: eccentricity (m) and phase (rad)
    in the order of its joints."""
    values = (float(eccentricity), float(phase))
    return [values[k] for k in config.order]


@dataclass(frozen=True, slots=True)
class Sample:
    """An operating point for the supervisor: sim time (ns), speed (rad/s), load (0..1)."""

    t_ns: int
    speed: float
    load: float


@dataclass(frozen=True, slots=True)
class Problem:
    """A rejected input: the line that says why, whether a report of its kind is due (at
    most one per REPORT_PERIOD_NS of its stamps), and whether it is the first of its kind."""

    text: str
    due: bool
    first: bool


class EdgeInputs:
    """Turns the messages of the chosen sources into operating points, and keeps the load of
    a source of its own. The load is the last valid one (there is none before the first)."""

    def __init__(self, config: EdgeConfig) -> None:
        self.config = config
        self.load = None
        self.rejected = 0  # inputs rejected here (those of engine_state are the supervisor's)
        self.kinds = {}  # kind of rejection: stamp (ns) of its last report
        self.waiting_since = None  # stamp (ns) of the first sample without a load

    def on_engine_state(self, t_ns: int, speed: float, load: float,
                        topic: str = ENGINE_STATE) -> Sample | Problem | None:
        """An engine state: the operating point if the speed comes from it (checked by the
        supervisor then), with its load or the load topic's; else its load taken."""
        c = self.config
        if c.speed_source != ENGINE_STATE:
            return self.take_load(load, t_ns, topic) if c.load_source == ENGINE_STATE else None
        if c.load_source == ENGINE_STATE:
            return Sample(t_ns, speed, load)
        return self._sample(t_ns, speed, topic)

    def on_joint_state(self, t_ns: int, names: Sequence[str], velocities: Sequence[float],
                       topic: str = JOINT_STATES) -> Sample | Problem:
        """The operating point of a JointState: the velocity of ``speed.joint`` (rad/s)."""
        joint = self.config.speed_joint
        if joint not in names:
            return self._problem('joint', f'{topic} rejected: joint {shown(joint)} is not in it '
                                          f'(its joints: {shown(", ".join(names), 120)}); set '
                                          'speed.joint', t_ns)
        index = list(names).index(joint)
        if index >= len(velocities):
            return self._problem('velocity', f'{topic} rejected: {len(velocities)} velocities '
                                             f'for {len(names)} joints, none for {shown(joint)}',
                                 t_ns)
        return self._sample(t_ns, velocities[index], topic)

    def on_speed(self, t_ns: int, speed: float, topic: str = SPEED) -> Sample | Problem:
        """The operating point of a speed (rad/s) received at sim time ``t_ns``."""
        return self._sample(t_ns, speed, topic)

    def take_load(self, load: float, t_ns: int, topic: str = LOAD) -> Problem | None:
        """Takes a load (0..1) received at ``t_ns``; the Problem of one outside [0, 1]."""
        problem = engine_state_problem(0.0, load)
        if problem:
            return self._problem('load', f'{topic} rejected: load {load!r} must be a fraction '
                                         'of full load in [0, 1]; the last valid one holds',
                                 t_ns)
        self.load = min(max(float(load), 0.0), 1.0)
        return None

    def actuator_positions(self, names: Sequence[str],
                           positions: Sequence[float]) -> tuple[float, float] | None:
        """The eccentricity (m) and phase (rad) of the actuators' joints in a JointState, as a
        joint state broadcaster publishes them; None unless both are there."""
        found = []
        for joint in (self.config.eccentricity_joint, self.config.phase_joint):
            if joint not in names or list(names).index(joint) >= len(positions):
                return None
            found.append(float(positions[list(names).index(joint)]))
        return found[0], found[1]

    def _sample(self, t_ns, speed, topic):
        if self.load is None:
            # The first samples may come before the first load (the sim sends its joints
            # first): said once it has lasted REPORT_PERIOD_NS.
            self.waiting_since = t_ns if self.waiting_since is None else self.waiting_since
            if 0 <= t_ns - self.waiting_since < REPORT_PERIOD_NS:
                self.rejected += 1
                return Problem('', False, False)
            return self._problem('no load', f'{topic}: no valid load yet (load.source '
                                            f'{self.config.load_source}): not answered', t_ns)
        problem = engine_state_problem(speed, self.load)
        if problem:
            return self._problem('value', problem.replace('engine_state', topic, 1), t_ns)
        return Sample(t_ns, float(speed), self.load)

    def _problem(self, kind, text, t_ns):
        self.rejected += 1
        last = self.kinds.get(kind)
        due = last is None or not 0 <= t_ns - last < REPORT_PERIOD_NS
        if due:
            self.kinds[kind] = t_ns
        return Problem(text, due, last is None)


def type_name(module: str, name: str) -> str:
    """The ROS name (``pkg/msg/Name``) of the message class ``name`` of Python ``module``."""
    return f'{module.split(".")[0]}/msg/{name}'


def type_mismatches(taken: Mapping[str, str],
                    offered: Mapping[str, Sequence[str]]) -> list[str]:
    """One line per topic (of ``taken``: topic -> the type a node takes on it) whose
    publishers (``offered``: topic -> their types) offer another type: their messages never
    arrive, as after a remap to a topic of another type."""
    lines = []
    for topic, kind in sorted(taken.items()):
        others = sorted(set(offered.get(topic, ())) - {kind})
        if others:
            lines.append(f'{topic}: its publishers offer {", ".join(others)}, this node takes '
                         f'{kind}: nothing arrives (check the remaps, --ros-args -r)')
    return lines
