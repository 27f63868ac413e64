"""The benchmark of ``kdf import``: a torque and an angle channel at 10 kHz (10 minutes; 1 with
``quick``) from MDF4, and shorter TDMS and CSV files, into MCAP bags; the baseline is rosbags'
own writer fed one serialised message at a time (as ``kdf rig`` writes), measured in the same
run on 10 s (2 s) of the same signals."""
import datetime
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

RATE = 10_000.0  # Hz
START = datetime.datetime(2024, 5, 1, 10, 0, tzinfo=datetime.timezone.utc)


def pair(seconds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, torque N m, angle rad) of ``seconds`` at RATE: 3000 rpm, orders 1.5 and 3."""
    t = np.arange(int(round(seconds * RATE))) / RATE
    angle = 100.0 * np.pi * t
    return t, 40.0 * np.cos(1.5 * angle) + 12.0 * np.cos(3.0 * angle + 0.4), angle


def write_mdf(path: Path, seconds: float) -> None:
    from asammdf import MDF, Signal
    t, torque, angle = pair(seconds)
    mdf = MDF(version='4.10')
    mdf.append([Signal(torque, t, name='torque', unit='N m'),
                Signal(angle, t, name='angle', unit='rad')])
    mdf.header.start_time = START
    mdf.save(path, overwrite=True)
    mdf.close()


def write_tdms(path: Path, seconds: float) -> None:
    from nptdms import ChannelObject, TdmsWriter
    _, torque, angle = pair(seconds)
    wave = {'wf_start_time': np.datetime64(START.replace(tzinfo=None), 'us'),
            'wf_increment': 1.0 / RATE}
    with TdmsWriter(path) as writer:
        writer.write_segment([
            ChannelObject('daq', 'torque', torque, properties={**wave, 'unit_string': 'N m'}),
            ChannelObject('daq', 'angle', angle, properties={**wave, 'unit_string': 'rad'})])


def write_csv(path: Path, seconds: float) -> None:
    t, torque, angle = pair(seconds)
    np.savetxt(path, np.column_stack((t, torque, angle)), delimiter=',', fmt='%.17g',
               header='time [s],torque [N m],angle [rad]', comments='')


def import_rate(source: Path, out: Path) -> float:
    """Samples per second of importing ``source`` into the new bag ``out`` (in this process,
    its modules loaded)."""
    from kdf_analysis.rigdata.channels import read_recording
    from kdf_analysis.rigdata.convert import write_bag
    from kdf_analysis.rigdata.mapping import ImportMap
    from kdf_analysis.rigdata.plan import plan
    started = time.perf_counter()
    recording = read_recording(source)
    try:
        planned = plan(recording, ImportMap())
        write_bag(recording, planned, out)
    finally:
        recording.close()
    samples = sum(t.time.seconds.size for t in planned.topics)
    return samples / (time.perf_counter() - started)


def per_message_rate(out: Path, seconds: float) -> float:
    """Samples per second of rosbags' Writer fed one message at a time (the way kdf rig
    writes), for the same two channels as Float64 topics."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    Float64 = store.types['std_msgs/msg/Float64']
    t, torque, angle = pair(seconds)
    started = time.perf_counter()
    ns = (START.timestamp() * 1e9 + np.rint(t * 1e9)).astype(np.int64).tolist()
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        channels = [writer.add_connection(name, Float64.__msgtype__, typestore=store)
                    for name in ('/torque', '/angle')]
        for stamp, a, b in zip(ns, torque.tolist(), angle.tolist(), strict=True):
            for connection, value in zip(channels, (a, b), strict=True):
                writer.write(connection, stamp,
                             store.serialize_cdr(Float64(data=value), Float64.__msgtype__))
    return 2 * t.size / (time.perf_counter() - started)


def bench_rigdata_import(quick: bool) -> list[dict]:
    minutes = 1.0 if quick else 10.0
    short = 10.0 if quick else 60.0  # s of the TDMS and CSV files
    part = 2.0 if quick else 10.0  # s the baseline writes (20,000 messages a second)
    folder = Path(tempfile.mkdtemp(prefix='kdf-bench-import-'))
    try:
        write_mdf(folder / 'warm.mf4', 0.1)
        import_rate(folder / 'warm.mf4', folder / 'warm')  # the modules loaded once
        write_mdf(folder / 'run.mf4', 60.0 * minutes)
        mdf = import_rate(folder / 'run.mf4', folder / 'mdf')
        baseline = per_message_rate(folder / 'baseline', part)
        rows = [{'name': f'kdf import, MDF4 {minutes:g} min of 2 channels at 10 kHz -> MCAP',
                 'figure': mdf / 1e6, 'unit': 'M samples / s', 'target': '>= 1',
                 'baseline': baseline / 1e6,
                 'baseline_name': "rosbags' Writer, one Float64 message at a time",
                 'ratio': mdf / baseline}]
        for kind, write in (('TDMS', write_tdms), ('CSV', write_csv)):
            source = folder / f'run.{kind.lower()}'
            write(source, short)
            rate = import_rate(source, folder / kind)
            rows.append({'name': f'kdf import, {kind} {short:g} s of 2 channels at 10 kHz -> '
                                 'MCAP', 'figure': rate / 1e6, 'unit': 'M samples / s',
                         'target': '-'})
        return rows
    finally:
        shutil.rmtree(folder, ignore_errors=True)
