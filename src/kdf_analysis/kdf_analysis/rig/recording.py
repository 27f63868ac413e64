"""Rig recordings as rosbag2 (MCAP by default, sqlite3 on request), written with ``rosbags``
(pure Python, no rclpy) and read back for estimation and validation.

Topics (stamped with the sample time; the bag time of each message is its stamp):

- ``/joint_states`` (``sensor_msgs/JointState``): joints ``stand_flywheel`` (position,
  velocity, effort = motor torque), ``carrier`` (effort = torque-sensor torque), ``planet``
  (effort = the mesh force's torque on the planet), ``flywheel`` (effort NaN: not measured);
  positions unwrapped, rad; velocities rad/s; efforts N m;
- ``/rig/measurements`` (``kdf_msgs/RigMeasurement``): what the paper's rig measures, with
  the set-point and the mechanism's eccentricity and phase."""
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kdf_analysis.bags.reader import reading
from kdf_sim.common.units import RPM, wrap_phase
from kdf_sim.common.validation import InputError, shown

if TYPE_CHECKING:  # rosbags is imported where a bag is opened, not with this module
    from rosbags.typesys.store import Typestore

    from kdf_analysis.bags.options import RigRequest

JOINT_STATES = '/joint_states'
MEASUREMENTS = '/rig/measurements'
MEASUREMENT_TYPE = 'kdf_msgs/msg/RigMeasurement'
JOINTS = ('stand_flywheel', 'carrier', 'planet', 'flywheel')
FIELDS = ('torque_sensor_torque', 'rod_force', 'carrier_angle', 'carrier_speed',
          'stand_acceleration', 'stand_speed', 'speed_setpoint', 'motor_torque', 'eccentricity',
          'phase')
STORAGES = ('mcap', 'sqlite3')
# What a rig recording may hold: samples (memory: 8 bytes a value, 11 values a sample, and
# every model run of a fit as long), the magnitude of every value, the set-point (rad/s).
MAX_SAMPLES = 2_000_000
LIMIT = 1e9
SETPOINT = (30.0 * RPM * (1 - 1e-9), 6000.0 * RPM * (1 + 1e-9))  # kdf rig's, rounding included
STAMPS = (0.0, 2.0 ** 31)  # s: a header stamp's seconds are an int32
RATE = (10.0, 1e6)  # Hz: the sample rates the rig model runs at
UNITS = {'time': ' s', 'speed_setpoint': ' rad/s (30 to 6000 rpm)',
         'eccentricity': " m (the rig's travel)", 'phase': ' rad'}


def message_definition(msgtype: str) -> str:
    """The .msg text of an installed interface (``pkg/msg/Name``): from the ament prefixes,
    or this interpreter's prefix where the kdf_msgs build installs it."""
    package, _, name = msgtype.partition('/msg/')
    ament = os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
    prefixes = [p for p in ament if p] + [sys.prefix]
    for prefix in prefixes:
        path = Path(prefix) / 'share' / package / 'msg' / f'{name}.msg'
        if path.exists():
            return path.read_text(encoding='utf-8')
    raise InputError('kdf_msgs', f'{msgtype} is not installed (run make setup)')


def typestore() -> 'Typestore':
    """The rosbags typestore of ROS 2 Jazzy with kdf's rig message registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(message_definition(MEASUREMENT_TYPE), MEASUREMENT_TYPE))
    return store


class RigBagWriter:
    """Writes rig signals (``kdf_sim.rig`` dicts) into a new bag; a context manager that
    closes the bag (index, summary, metadata) whatever ends the block."""

    def __init__(self, path: str | Path, storage: str = 'mcap', eccentricity: float = 0.0,
                 phase: float = 0.0):
        from rosbags.rosbag2 import StoragePlugin, Writer
        if storage not in STORAGES:
            raise InputError('--storage', f'{shown(storage)} is not one of {", ".join(STORAGES)}')
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
            raise InputError('--bag', f'{_name(path)} exists: give a new folder')
        self.store = typestore()
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self.writer = Writer(self.path, version=9, storage_plugin=plugin)
        self.eccentricity, self.phase = eccentricity, phase
        self.messages = 0
        self.opened = False

    def __enter__(self) -> 'RigBagWriter':
        from rosbags.rosbag2 import WriterError
        try:
            self.writer.open()
        except WriterError:  # made by another process since the check above
            raise InputError('--bag', f'{_name(self.path)} exists: give a new folder') from None
        self.opened = True  # the folder is this writer's
        types = self.store.types
        self.JointState = types['sensor_msgs/msg/JointState']
        self.Measurement = types[MEASUREMENT_TYPE]
        self.Header = types['std_msgs/msg/Header']
        self.Time = types['builtin_interfaces/msg/Time']
        self.joints = self.writer.add_connection(JOINT_STATES, self.JointState.__msgtype__,
                                                 typestore=self.store)
        self.measurements = self.writer.add_connection(MEASUREMENTS, MEASUREMENT_TYPE,
                                                       typestore=self.store)
        return self

    def __exit__(self, *exc: object) -> bool:
        self.writer.close()
        return False

    def write(self, signals: dict[str, np.ndarray], r_pg: float, start_s: float = 0.0) -> None:
        """Writes the samples of one chunk of signals (times ``start_s + signals['time']``);
        ``r_pg`` (m) turns the mesh force into its torque on the planet."""
        serialize = self.store.serialize_cdr
        s = signals
        # The flywheel angle unwrapped: it stays within a turn of the carrier's.
        flywheel = s['carrier_angle'] + wrap_phase(s['flywheel_angle'] - s['carrier_angle'])
        for i, t in enumerate(s['time'].tolist()):
            ns = int(round((start_s + t) * 1e9))
            stamp = self.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            header = self.Header(stamp=stamp, frame_id='rig')
            joint_state = self.JointState(
                header=header, name=list(JOINTS),
                position=np.array([s['stand_angle'][i], s['carrier_angle'][i],
                                   s['planet_angle'][i], flywheel[i]]),
                velocity=np.array([s['stand_speed'][i], s['carrier_speed'][i],
                                   s['planet_speed'][i], s['flywheel_speed'][i]]),
                effort=np.array([s['motor_torque'][i], s['torque_sensor'][i],
                                 -s['mesh_force'][i] * r_pg, math.nan]))
            measurement = self.Measurement(
                header=header, torque_sensor_torque=s['torque_sensor'][i],
                rod_force=s['rod_force'][i], carrier_angle=s['carrier_angle'][i],
                carrier_speed=s['carrier_speed'][i],
                stand_acceleration=s['stand_acceleration'][i], stand_speed=s['stand_speed'][i],
                speed_setpoint=s['speed_setpoint'][i], motor_torque=s['motor_torque'][i],
                eccentricity=self.eccentricity, phase=self.phase)
            self.writer.write(self.joints, ns, serialize(joint_state, self.JointState.__msgtype__))
            self.writer.write(self.measurements, ns, serialize(measurement, MEASUREMENT_TYPE))
            self.messages += 2


def read_rig_bag(bag: str | Path,
                 progress: Callable[[int, int], None] | None = None) -> dict[str, np.ndarray]:
    """The ``/rig/measurements`` of a bag as arrays: ``time`` (s, header stamps) and every
    field of RigMeasurement (``torque_sensor_torque`` ...), in time order, decoded in bulk.
    InputError for a bag without them, with more than MAX_SAMPLES of them, or with values no
    rig records (``check_recording``)."""
    from kdf_analysis.bags.bulk import TooMany, decode
    from kdf_analysis.bags.paths import SignalPath, resolve, stamp_paths
    with reading(bag) as reader:
        connections = [c for c in reader.connections if c.topic == MEASUREMENTS]
        if not connections:
            topics = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
            raise InputError('BAG', f'{_name(bag)} has no {MEASUREMENTS} (a rig recording of '
                                    f'kdf rig); topics: {shown(topics, 200, quote=False)}')
        if connections[0].msgtype != MEASUREMENT_TYPE:
            raise InputError('BAG', f'{MEASUREMENTS} holds {shown(connections[0].msgtype)}, '
                                    f'not {MEASUREMENT_TYPE}')
        connections = [c for c in connections if c.msgtype == MEASUREMENT_TYPE]
        too_many = InputError('BAG', f'{_name(bag)}: {MEASUREMENTS} holds more than '
                                     f'{MAX_SAMPLES:.0e} messages, the most a rig recording may '
                                     f'have ({MAX_SAMPLES / 5000:g} s at 5 kHz)')
        if sum(c.msgcount for c in connections) > MAX_SAMPLES:
            raise too_many
        fielddefs = reader.typestore.fielddefs
        stamps = stamp_paths(MEASUREMENT_TYPE, fielddefs)
        try:
            paths = [resolve(SignalPath(MEASUREMENTS, name, ((name, None),)), MEASUREMENT_TYPE,
                             fielddefs, 'BAG').steps for name in FIELDS]
        except InputError as error:
            raise InputError('BAG', f"the bag's definition of {MEASUREMENT_TYPE}: "
                                    f'{error.message}') from None
        if stamps is None:
            raise InputError('BAG', f"the bag's definition of {MEASUREMENT_TYPE} has no header")
        try:
            columns = decode(reader, connections, MEASUREMENT_TYPE, paths,
                             (stamps[0].steps, stamps[1].steps), progress, MAX_SAMPLES)
        except TooMany:
            raise too_many from None
    done = columns.receive.size
    if done < 2:
        raise InputError('BAG', f'{_name(bag)}: {MEASUREMENTS} holds {done} messages')
    order = np.argsort(columns.stamp, kind='stable')
    data = {name: values[order] for name, values in zip(('time',) + FIELDS,
                                                          [columns.stamp] + columns.values,
                                                          strict=True)}
    check_recording(data, bag)
    return data


def read_rig_signals(bag: str | Path, request: 'RigRequest', eccentricity: float, phase: float,
                     progress: Callable[[int, int], None] | None = None
                     ) -> dict[str, np.ndarray]:
    """The arrays of ``read_rig_bag`` from signals named by path (``bags.options``): the
    torque on its own times, the carrier angle put on them as ``bags.signals`` puts an angle
    (a position as recorded, unwrapped), the speed, set-point, eccentricity and phase
    linearly (a number taken as it is; None: ``eccentricity``, ``phase``), over the span
    where all are defined; the carrier speed without a path the angle's derivative. The
    checks of ``check_recording``, naming the options."""
    from kdf_analysis.bags.angles import onto
    from kdf_analysis.bags.paths import SignalPath
    from kdf_analysis.bags.signals import angle_of, read_series
    source = request.angle
    given = {'--speed': request.speed, '--setpoint': request.setpoint,
             '--eccentricity': request.eccentricity, '--phase': request.phase}
    wanted = {'--signal': request.signal, source.option: source.path}
    wanted.update({o: p for o, p in given.items() if isinstance(p, SignalPath)})
    series = read_series(bag, wanted, progress)
    torque = series['--signal']
    t = torque.time
    if t.size > MAX_SAMPLES:
        raise InputError('--signal', f'{request.signal}: {t.size} samples, more than the '
                                     f'{MAX_SAMPLES:.0e} a rig recording may have')
    t_angle, angle, _ = angle_of(series[source.option], source, from_cycle=False)
    defaults = {'--eccentricity': eccentricity, '--phase': phase}

    def on_times(option):
        value = given[option]
        if not isinstance(value, SignalPath):
            return np.full(t.size, defaults[option] if value is None else value)
        s = series[option]
        keep = np.isfinite(s.value)
        return np.interp(t, s.time[keep], s.value[keep], left=np.nan, right=np.nan)
    data = {'time': t, 'torque_sensor_torque': torque.value,
            'carrier_angle': onto(t_angle, angle, t, source.option, str(source.path)),
            **{name: on_times(option) for name, option in (
                ('speed_setpoint', '--setpoint'), ('eccentricity', '--eccentricity'),
                ('phase', '--phase'))}}
    if request.speed is not None:
        data['carrier_speed'] = on_times('--speed')
    inside = np.flatnonzero(np.logical_and.reduce([np.isfinite(v) for v in data.values()]))
    if inside.size < 2:
        raise InputError('--signal', f'{request.signal}: fewer than two samples where every '
                                     'signal of the recording is defined (their times overlap '
                                     'too little)')
    data = {k: v[inside[0]:inside[-1] + 1] for k, v in data.items()}
    if request.speed is None:
        data['carrier_speed'] = np.gradient(data['carrier_angle'], data['time'])
    labels = {'time': '--signal (its times)', 'torque_sensor_torque': '--signal',
              'carrier_angle': source.option,
              'carrier_speed': '--speed' if request.speed else source.option,
              'speed_setpoint': '--setpoint', 'eccentricity': '--eccentricity',
              'phase': '--phase'}
    check_recording(data, bag, labels)
    return data


def check_recording(data: dict[str, np.ndarray], bag: str | Path,
                    labels: dict[str, str] | None = None) -> None:
    """InputError naming the field of ``/rig/measurements`` (or the option of ``labels`` that
    gave it) and the message, counted from 1 in time order, that holds what no rig recording
    can: a value that is not finite or beyond ``LIMITS``, two messages with one stamp, a gap
    (the samples must come at one rate), a set-point, eccentricity or phase outside what the
    rig model runs."""
    from kdf_sim.rig.model import DEFAULT_RIG, LIMITS
    labels = labels or {name: f'{MEASUREMENTS}.{name}' for name in FIELDS} | {
        'time': f'{MEASUREMENTS}.header.stamp'}
    ranges = dict.fromkeys(FIELDS, (-LIMIT, LIMIT))
    ranges.update(time=STAMPS, speed_setpoint=SETPOINT,
                  eccentricity=(0.0, DEFAULT_RIG.design.eccentricity_max), phase=LIMITS['phase'])
    for name, values in data.items():
        low, high = ranges[name]
        bad = np.flatnonzero(~((values >= low) & (values <= high)))
        if bad.size:
            value = float(values[bad[0]])
            allowed = (f'outside [{low:.6g}, {high:.6g}]{UNITS.get(name, "")}'
                       if math.isfinite(value) else 'every value must be finite')
            raise InputError(labels[name], f'message {bad[0] + 1} of {_name(bag)} holds '
                                           f'{value:g}: {allowed}')
    period = np.diff(data['time'])
    median = float(np.median(period))
    uneven = np.flatnonzero((period < 0.5 * median) | (period > 1.5 * median))
    if median <= 0.0 or uneven.size:
        i = int(uneven[0]) if uneven.size else 0
        raise InputError(labels['time'],
                         f'the samples of {_name(bag)} must come at one rate: '
                         f'{period[i]:.3g} s from message {i + 1} to {i + 2}, the median '
                         f'{median:.3g} s')
    if not RATE[0] * (1 - 1e-6) <= 1.0 / median <= RATE[1] * (1 + 1e-6):
        raise InputError(labels['time'],
                         f'the sample rate of {_name(bag)} must be in [{RATE[0]:g}, '
                         f'{RATE[1]:g}] Hz, got {1.0 / median:.4g} Hz')


def _name(bag: str | Path) -> str:
    return shown(str(bag), 200, quote=False)
