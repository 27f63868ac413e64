"""The whole kdf graph in one process: sim, controller and analysis nodes on one
executor, plus a monitor that collects what the graph publishes for the run summary."""
import math
import os
import time
from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from kdf_analysis.nodes.analysis_node import AnalysisNode
from kdf_control.nodes.control_node import ControlNode
from kdf_msgs.msg import ActuatorCommand, ActuatorState, DrivetrainTorques, EngineState, OrderTrack
from kdf_sim.common.outputs import ResourceError
from kdf_sim.common.progress import Progress
from kdf_sim.common.units import RPM
from kdf_sim.nodes.sim_node import SimNode
from kdf_sim.ros.messages import stamp_ns
from kdf_sim.ros.parameters import use_sim_time
from kdf_sim.ros.spin import spin

# The built-in scenario: a full-load run-up of the built-in engine.
BUILTIN_SCENARIO = {
    'profile.time': [0.0, 1.0, 11.0],
    'profile.speed_rpm': [1000.0, 1000.0, 4000.0],
    'profile.load': [1.0, 1.0, 1.0],
    'duration': 11.0,
}

# Topics every node of any graph shares (or, for /diagnostics, that other programs may well
# publish on without disturbing the run): no check of their publishers.
SHARED_TOPICS = ('/rosout', '/parameter_events', '/diagnostics')
CHECK_PERIOD = 0.5  # s of wall time between looks for another graph's publishers

TOPICS = {
    '/clock': Clock, 'joint_states': JointState, 'engine_state': EngineState,
    'drivetrain_torques': DrivetrainTorques, 'actuator_state': ActuatorState,
    'actuator_command': ActuatorCommand, 'order_tracks': OrderTrack,
    '/diagnostics': DiagnosticArray,
}


class Monitor(Node):
    """Counts the messages on ``topics`` (default: every topic of the graph) and keeps the
    order tracks. The main job watches only the order tracks and diagnostics: a monitor on
    every topic doubles the messages the process handles (measured: real-time factor 0.84
    with it, 1.33 without, at 1 kHz); the other counts come from the nodes that consume them."""

    def __init__(self, topics=None, **kwargs):
        super().__init__('kdf_run_monitor', **kwargs)
        use_sim_time(self)
        topics = TOPICS if topics is None else {topic: TOPICS[topic] for topic in topics}
        self.counts = {topic: 0 for topic in topics}
        self.tracks = []
        self.last_stamp_ns = 0
        for topic, kind in topics.items():
            self.create_subscription(
                kind, topic, lambda msg, topic=topic: self._on_message(topic, msg), 1000)

    def _on_message(self, topic, msg):
        self.counts[topic] += 1
        if topic == 'order_tracks':
            self.tracks.append(msg)
        elif topic == '/clock':
            self.last_stamp_ns = stamp_ns(msg.clock)


def run(args, defaults=None, control=(), progress=True, label='kdf run', analysis=(), extra=()):
    """Runs the graph until the sim's scenario ends; returns (exit code, summary dict).
    ``args`` are the process arguments with any ROS arguments, ``defaults`` the sim
    parameter defaults of the scenario (BUILTIN_SCENARIO if None), ``control`` parameters
    the controller must take (they win over the command line), ``analysis`` likewise for the
    analysis node; ``extra`` makes more nodes for the executor (each called once, e.g. the
    live view)."""
    defaults = BUILTIN_SCENARIO if defaults is None else defaults
    started = time.monotonic()
    bar, disturbed, next_check = [], [], [started + CHECK_PERIOD]

    def build():
        sim = SimNode(defaults=defaults)
        bar.append(Progress(label, sim.duration or math.inf, 's of sim time', enabled=progress))
        controller = ControlNode(parameter_overrides=list(control)) if control else ControlNode()
        tracker = AnalysisNode(parameter_overrides=list(analysis)) if analysis else AnalysisNode()
        return [sim, controller, tracker, Monitor(topics=('order_tracks', '/diagnostics')),
                *(make() for make in extra)]

    def finish(nodes, interrupted):
        bar[0].close()
        found = received_more_than_sent(*nodes[:4])
        if found and not interrupted and not disturbed:
            disturbed.append(found)
        return summarise(nodes[:4], time.monotonic() - started, interrupted)

    def tick(nodes):
        bar[0].update(nodes[0].steps * nodes[0].period_ns * 1e-9)
        if time.monotonic() >= next_check[0] and not disturbed:
            next_check[0] = time.monotonic() + CHECK_PERIOD
            found = foreign_publishers(nodes)
            if found:
                disturbed.append(found)

    code, summary = spin(build, args, done=lambda nodes: nodes[0].finished or bool(disturbed),
                         tick=tick, finish=finish)
    if disturbed:
        domain = os.environ.get('ROS_DOMAIN_ID', '0')
        raise ResourceError(f'{label}: another ROS graph on this machine (ROS domain {domain}) '
                            f'publishes into this one: {disturbed[0]}; its results would mix '
                            'with this run\'s, so it stopped (give the other graph or this run '
                            'a ROS_DOMAIN_ID of its own)')
    return code, summary


def foreign_publishers(nodes):
    """What shows another graph on the domain: a topic the nodes take in that has more
    publishers than the nodes' own (None if there is none)."""
    own = Counter(p.topic_name for node in nodes for p in node.publishers)
    heard = {s.topic_name for node in nodes for s in node.subscriptions} - set(SHARED_TOPICS)
    for topic in sorted(heard):
        extra = nodes[0].count_publishers(topic) - own[topic]
        if extra > 0:
            return f'{topic} has {extra} publisher{"s" if extra > 1 else ""} outside this run'
    return None


def received_more_than_sent(sim, control, analysis, monitor):
    """What shows another graph's messages among the nodes' own after a run: a node that took
    in more of a topic than the graph sent on it (None if none did)."""
    counts = (('joint_states', analysis.received, sim.published),
              ('engine_state', control.received_inputs, sim.controls),
              ('actuator_command', sim.commands_received, control.commands_published),
              ('order_tracks', monitor.counts['order_tracks'], analysis.tracks))
    for topic, received, sent in counts:
        if received > sent:
            return f'{received} messages on {topic} were received, {sent} sent in this run'
    return None


def summarise(nodes, wall_time, interrupted):
    sim, control, analysis, monitor = nodes
    sim_time = sim.steps * sim.period_ns * 1e-9

    main_order = float(analysis.tracker.orders[0])
    speed_rpm, amplitude_rpm, times = [], [], []
    for track in monitor.tracks:
        speed_rpm.append(track.speed / RPM)
        amplitude_rpm.append(track.amplitudes[0] / RPM)
        times.append(stamp_ns(track.header.stamp) * 1e-9)
    return {
        'interrupted': interrupted,
        'sim_time_s': sim_time,
        'wall_time_s': wall_time,
        'real_time_factor': sim_time / wall_time if wall_time > 0 else math.nan,
        # Each topic's count where it is consumed (sent, for those without a consumer here);
        # for actuator_command the commands that answer a sample (not the watchdog's).
        'messages': {'/clock': sim.controls, 'joint_states': analysis.received,
                     'engine_state': control.received_inputs, 'drivetrain_torques': sim.published,
                     'actuator_state': sim.controls, 'actuator_command': sim.answered,
                     'order_tracks': monitor.counts['order_tracks'],
                     '/diagnostics': monitor.counts['/diagnostics']},
        'control_mode': control.params['mode'],
        'final_eccentricity': sim.eccentricity.position,
        'final_phase': sim.phase.position,
        'main_order': main_order,
        'tracked_signal': analysis.signal,
        'track_time_s': times,
        'speed_rpm': speed_rpm,
        'crank_main_order_rpm': amplitude_rpm,
        # The graph's own pace, from the sim's first sample to its last (no start-up).
        'stepping_real_time_factor': sim_time / (sim.last_publish_wall - sim.first_publish_wall)
        if sim.published > 1 else math.nan,
        # After the start-up (discovery, first calls): the first 0.5 s of samples left out.
        'latency_s': latency_figures(sim.latencies()),
    }


def latency_figures(latencies):
    """Median, 99th percentile and largest of the loop latencies (s: from a sample leaving the
    sim to the command answering it arriving there), and their count."""
    import numpy as np
    if not len(latencies):
        return {'count': 0}
    values = np.asarray(latencies)
    return {'count': int(values.size), 'median': float(np.median(values)),
            'p99': float(np.percentile(values, 99)), 'max': float(values.max())}
