"""The live view: the running graph served over the Foxglove WebSocket protocol (subprotocol
foxglove.sdk.v1). A client as the protocol specifies it (subscribe to the advertised channels,
decode the binary message frames) receives every channel's messages during a run, decodes
them (rclpy) and finds the values the run published; a decoder built from nothing but the
advertised schema (rosbags) reads the same values. The schemas are ROS 2's .msg definitions
concatenated as rosbag2 does; the shipped Foxglove layout plots fields the graph publishes."""
import ast
import asyncio
import fnmatch
import json
import socket
import struct
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

import pytest
import websockets
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from harness import KDF, executor_with, kdf_env, spin_until, start_kdf
from kdf_analysis.graph.inprocess import TOPICS
from kdf_analysis.live import schemas
from kdf_analysis.live.server import layout_file
from kdf_analysis.nodes.analysis_node import AnalysisNode
from kdf_analysis.nodes.foxglove_node import FoxgloveNode
from kdf_control.nodes.control_node import ControlNode
from kdf_sim.nodes.sim_node import SimNode
from kdf_sim.ros.messages import stamp_ns

CLASSES = {f'/{t}'.replace('//', '/'): kind for t, kind in TOPICS.items()}
SIM_TOPICS = ('/clock', '/joint_states', '/engine_state', '/drivetrain_torques', '/actuator_state')


class Client:
    """A Foxglove WebSocket client in a thread of its own: subscribes to every channel the
    server advertises and keeps each message (receive time, CDR payload) by topic."""

    def __init__(self, port):
        self.port, self.channels, self.messages, self.times = port, {}, {}, []
        self.stop = threading.Event()
        self.error = None
        self.thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self.thread.start()

    async def _run(self):
        try:
            await self._listen()
        except websockets.ConnectionClosed:
            pass  # the server went away: the run is over
        except Exception as error:  # reported by the test
            self.error = error

    async def _listen(self):
        deadline = time.monotonic() + 60
        while True:  # until the server listens
            try:
                ws = await websockets.connect(f'ws://127.0.0.1:{self.port}', max_size=None,
                                              subprotocols=['foxglove.sdk.v1'])
                break
            except OSError:
                if time.monotonic() > deadline or self.stop.is_set():
                    raise
                await asyncio.sleep(0.1)
        async with ws:
            assert ws.subprotocol == 'foxglove.sdk.v1'
            subscriptions = {}
            while not self.stop.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.1)
                except asyncio.TimeoutError:
                    continue
                if isinstance(frame, str):
                    message = json.loads(frame)
                    if message['op'] == 'advertise':
                        new = []
                        for channel in message['channels']:
                            self.channels[channel['topic']] = channel
                            subscriptions[len(subscriptions) + 1] = channel['topic']
                            new.append({'id': len(subscriptions), 'channelId': channel['id']})
                        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': new}))
                elif frame[0] == 1:  # message data: subscription, receive time, payload
                    sid, received = struct.unpack_from('<IQ', frame, 1)
                    self.messages.setdefault(subscriptions[sid], []).append(
                        (received, bytes(frame[13:])))
                elif frame[0] == 2:  # time
                    self.times.append(struct.unpack_from('<Q', frame, 1)[0])

    def close(self):
        self.stop.set()
        self.thread.join(timeout=10)


class Probe(Node):
    def __init__(self, context):
        super().__init__('kdf_test_probe', context=context)
        self.messages = {topic: [] for topic in CLASSES}
        for topic, kind in CLASSES.items():
            self.create_subscription(kind, topic, self.messages[topic].append, 10000)


def decoded(client, topic):
    return [deserialize_message(data, CLASSES[topic]) for _, data in client.messages[topic]]


def stamp(msg):
    return stamp_ns(msg.clock if isinstance(msg, Clock) else msg.header.stamp)


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    """A second of the graph (sim, controller in fixed mode, analysis) with the live view, a
    client subscribed to every channel before the sim starts; after the run the client goes."""
    import os
    import random

    import domain_coordinator
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    os.environ['ROS_LOG_DIR'] = str(tmp_path_factory.mktemp('ros_log'))
    rng = random.Random()
    with domain_coordinator.domain_id(selector=lambda: rng.randint(1, 100)) as domain:
        context = Context()
        rclpy.init(context=context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        live = FoxgloveNode(context=context, parameter_overrides=[Parameter('port', value=0)])
        client = Client(live.view.port)
        try:
            with executor_with(context, live) as executor:
                yield _run(executor, context, client, live)
        finally:
            client.close()
            rclpy.try_shutdown(context=context)


def _run(executor, context, client, live):
    assert spin_until(executor, lambda: len(client.channels) == len(TOPICS)
                      and all(s.channel.has_sinks() for s in live.view.served.values()),
                      timeout=30), client.error
    # The sim starts once the live view's taps (and the analysis and controller) hear it:
    # every sample reaches the client.
    sim = SimNode(context=context, defaults={'duration': 1.0, 'wait_subscribers': 2,
                                             'profile.speed_rpm': [1500.0]})
    probe = Probe(context)
    nodes = [sim, ControlNode(context=context, parameter_overrides=[
        Parameter('mode', value='fixed'), Parameter('fixed.eccentricity', value=0.002)]),
        AnalysisNode(context=context), probe]
    for node in nodes:
        executor.add_node(node)
    assert spin_until(executor, lambda: sim.finished, timeout=120)
    spin_until(executor, lambda: False, timeout=1.0)
    tapped = set(live.taps)
    client.close()
    # Nobody watching: the live view takes nothing from the graph.
    untapped = spin_until(executor, lambda: not live.taps, timeout=10)
    for node in nodes:
        executor.remove_node(node)
        node.destroy_node()
    return client, probe, sim, tapped, untapped


def test_every_channel_is_received_and_decodes_to_what_the_run_published(live_run):
    client, probe, sim, _, _ = live_run
    assert client.error is None
    assert set(client.channels) == set(CLASSES)
    for topic, channel in client.channels.items():
        assert (channel['encoding'], channel['schemaEncoding']) == ('cdr', 'ros2msg')
        kind = CLASSES[topic]
        assert channel['schemaName'] == f'{kind.__module__.split(".")[0]}/msg/{kind.__name__}'
        got, sent = decoded(client, topic), probe.messages[topic]
        assert got, f'nothing received on {topic}'
        # Every message the run published, in order, the same values (compared as their
        # repr, which shows every field: a NaN field is not == itself, and serialised bytes
        # differ in their padding); the controller's watchdog and the nodes' diagnostics go
        # on after the sim's end, and the client left before the probe.
        if topic in SIM_TOPICS:
            assert len(got) == len(sent) == sim.published, topic
        got, sent = [repr(m) for m in got], [repr(m) for m in sent]
        if topic == '/diagnostics':  # from every node: interleaved in either order
            assert not Counter(got) - Counter(sent)
        else:
            assert got == sent[:len(got)], topic
    answers = [c for c in decoded(client, '/actuator_command') if c.mode != c.MODE_FALLBACK]
    assert len(answers) == sim.published == 1001
    # The frames are timed by the messages' stamps (sim time), and the server tells the time.
    assert [t for t, _ in client.messages['/joint_states']] == [
        stamp(m) for m in probe.messages['/joint_states']]
    assert client.times and max(client.times) >= 10 ** 9 - 20_000_000
    # The values of the run: the actuators reached the fixed eccentricity.
    last = decoded(client, '/actuator_state')[-1]
    assert last.eccentricity == pytest.approx(sim.eccentricity.position) == pytest.approx(
        0.002, rel=1e-3)


def test_a_decoder_built_from_the_advertised_schema_reads_the_same(live_run):
    client, probe, _, _, _ = live_run
    for topic, channel in client.channels.items():
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(channel['schema'], channel['schemaName']))
        _, data = client.messages[topic][-1]
        value = store.deserialize_cdr(data, channel['schemaName'])
        sent = probe.messages[topic][-1]
        header = value.clock if topic == '/clock' else value.header.stamp
        assert header.sec * 10 ** 9 + header.nanosec == stamp(sent), topic
        if topic == '/order_tracks':
            assert list(value.amplitudes) == list(sent.amplitudes)
        if topic == '/joint_states':
            assert list(value.name) == list(sent.name)
            assert list(value.velocity) == list(sent.velocity)


def test_a_topic_is_taken_only_while_a_client_subscribes(live_run):
    _, _, _, tapped, untapped = live_run
    assert tapped == set(CLASSES) and untapped


# The schemas, against rosbag2's format.
def test_the_definition_concatenates_dependencies_as_rosbag2_does():
    texts = {('pkg', 'Outer'): 'pkg/Inner[] inners\nstd_msgs/Header header\nInner one\n',
             ('pkg', 'Inner'): '# comment\nuint8 K=1\nbuiltin_interfaces/Time t\nstring<=5 s\n',
             ('std_msgs', 'Header'): 'builtin_interfaces/Time stamp\nstring frame_id\n',
             ('builtin_interfaces', 'Time'): 'int32 sec\nuint32 nanosec\n'}
    bar = '=' * 80
    expected = (texts['pkg', 'Outer']
                + f'\n{bar}\nMSG: pkg/Inner\n' + texts['pkg', 'Inner']
                + f'\n{bar}\nMSG: builtin_interfaces/Time\n' + texts['builtin_interfaces', 'Time']
                + f'\n{bar}\nMSG: std_msgs/Header\n' + texts['std_msgs', 'Header'])
    assert schemas.full_definition('pkg/msg/Outer', lambda p, t: texts[p, t]) == expected
    with pytest.raises(ValueError):
        schemas.split_name('pkg/srv/X')


def test_stamps_are_read_from_the_cdr_of_stamped_types():
    msg = JointState(name=['a'])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
    data = serialize_message(msg)
    assert schemas.cdr_stamp_ns(data) == 12 * 10 ** 9 + 345
    big_endian = b'\x00\x00\x00\x00' + struct.pack('>iI', 3, 7) + b'\x00' * 8
    assert schemas.cdr_stamp_ns(big_endian) == 3 * 10 ** 9 + 7
    assert schemas.cdr_stamp_ns(data[:8]) is None
    read = schemas.share_reader(schemas.prefixes())
    for name, expected in (('sensor_msgs/msg/JointState', True),
                           ('kdf_msgs/msg/ActuatorCommand', True),
                           ('rosgraph_msgs/msg/Clock', True),
                           ('std_msgs/msg/Float64MultiArray', False)):
        definition = schemas.full_definition(name, read)
        assert schemas.stamped(definition, name.split('/')[0]) is expected, name
    assert not schemas.stamped('std_msgs/Header[] headers\n', 'x')
    with pytest.raises(LookupError):
        read('kdf_msgs', 'NoSuchMessage')


# The layout shipped.
LAYOUT_PANELS = {'Plot', 'DiagnosticSummary'}


def _leaves(tree):
    if isinstance(tree, str):
        return [tree]
    return _leaves(tree['first']) + _leaves(tree['second'])


def _field_exists(kind, path):
    for part in path.split('.'):
        name, _, index = part.partition('[')
        fields = kind.get_fields_and_field_types()
        if name not in fields or (index and 'sequence' not in fields[name]):
            return False
        value = getattr(kind(), name)
        kind = type(value) if hasattr(value, 'get_fields_and_field_types') else None
        if kind is None:
            return True
    return True


def test_the_layout_plots_fields_the_graph_publishes():
    import foxglove.layouts as fl
    layout = json.loads(layout_file().read_text())
    configs = layout['configById']
    assert sorted(_leaves(layout['layout'])) == sorted(configs)
    plot_keys = set(fl.PlotConfig()._to_dict()) | {'foxglovePanelTitle'}
    series_keys = set(fl.PlotSeries(value='x')._to_dict())
    paths = []
    for panel, config in configs.items():
        kind = panel.split('!')[0]
        assert kind in LAYOUT_PANELS
        if kind == 'DiagnosticSummary':
            assert config['topicToRender'] == '/diagnostics'
            assert set(config) <= set(fl.DiagnosticsSummaryConfig()._to_dict()) | {
                'foxglovePanelTitle'}
            continue
        assert set(config) <= plot_keys, panel
        for series in config['paths']:
            assert set(series) <= series_keys, panel
            paths.append(series['value'])
        if config['xAxisVal'] == 'custom':
            paths.append(config['xAxisPath']['value'])
    for path in paths:
        topic, _, field = path[1:].partition('.')
        assert f'/{topic}' in CLASSES and _field_exists(CLASSES[f'/{topic}'], field), path
    for wanted in ('/engine_state.speed', '/drivetrain_torques.engine_torque',
                   '/drivetrain_torques.compensation_torque', '/actuator_state.eccentricity',
                   '/actuator_command.eccentricity_target', '/actuator_state.phase',
                   '/actuator_command.phase_target', '/order_tracks.amplitudes[0]',
                   '/order_tracks.speed'):
        assert wanted in paths
    # Package data: the installed package carries it.
    setup = ast.parse((Path(__file__).parents[1] / 'src/kdf_analysis/setup.py').read_text())
    data = [ast.literal_eval(k.value.values[0]) for node in ast.walk(setup)
            if isinstance(node, ast.Call) for k in node.keywords if k.arg == 'package_data']
    assert any(fnmatch.fnmatch('data/foxglove_layout.json', glob) for glob in data[0])


# The CLI.
def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_kdf_run_serves_its_graph_live(ros_domain, tmp_path, table_file):
    import yaml
    table = tmp_path / 'table.yaml'
    table.write_text(yaml.safe_dump(table_file))
    config = tmp_path / 'run.yaml'
    config.write_text('run:\n  profile: {time: [0.0, 1.0], speed_rpm: [1500, 1500], '
                      'load: [1.0, 1.0]}\n')
    port = _free_port()
    # The sim waits for the live view's taps beside the analysis and the controller: the
    # client, once subscribed, gets the whole run.
    process = start_kdf(['run', '--foxglove-port', str(port), '--no-baseline', '--table',
                         str(table), '--config', str(config), '--json', '--out',
                         str(tmp_path / 'out'), '--ros-args', '-p',
                         'kdf_sim:wait_subscribers:=2.0'], ros_domain, tmp_path)
    client = Client(port)
    try:
        out, err = process.communicate(timeout=300)
        code = process.returncode
    finally:
        client.close()
    assert code == 0, err
    assert f'live view on ws://localhost:{port}' in err
    assert client.error is None and set(client.channels) == set(CLASSES)
    for topic in CLASSES:
        assert client.messages.get(topic), f'nothing on {topic}'
    tracks = decoded(client, '/order_tracks')
    summary = json.loads(out)
    assert [stamp_ns(t.header.stamp) * 1e-9 for t in tracks] == pytest.approx(
        summary['track_time_s'])
    assert len(client.messages['/joint_states']) == summary['messages']['joint_states'] == 1001


def test_a_port_in_use_is_one_line_and_exit_2(ros_domain, tmp_path):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        env = kdf_env(ros_domain, tmp_path)
        run = subprocess.Popen(KDF + ['run', '--foxglove', '--foxglove-port', str(port),
                                      '--out', str(tmp_path / 'out')], env=env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        node = start_kdf(['node', 'foxglove', '--ros-args', '-p', f'port:={port}'], ros_domain,
                         tmp_path)
        results = {'run': run.communicate(timeout=120), 'node': node.communicate(timeout=120)}
    assert run.returncode == 2 and node.returncode == 2
    assert results['run'][1] == (f'kdf: error: --foxglove-port: 127.0.0.1:{port} is in use by '
                                 'another program (another live view or foxglove_bridge?): '
                                 'give a free port\n')
    assert results['node'][1].strip().splitlines() == [
        f'error: port: 127.0.0.1:{port} is in use by another program (another live view or '
        'foxglove_bridge?): give a free port']
    assert not (tmp_path / 'out').exists()  # nothing done
