"""The whole kdf graph in one process: sim, controller and analysis nodes on one
executor, plus a monitor that collects what the graph publishes for the run summary."""
import math
import time

from kdf_control.control_node import ControlNode
from kdf_msgs.msg import ActuatorCommand, ActuatorState, DrivetrainTorques, EngineState, OrderTrack
from kdf_sim.profile import RPM
from kdf_sim.progress import Progress
from kdf_sim.rosutil import spin, stamp_ns, use_sim_time
from kdf_sim.sim_node import SimNode
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from diagnostic_msgs.msg import DiagnosticArray

from .analysis_node import AnalysisNode

# The built-in scenario: a full-load run-up of the built-in engine.
BUILTIN_SCENARIO = {
    'profile.time': [0.0, 1.0, 11.0],
    'profile.speed_rpm': [1000.0, 1000.0, 4000.0],
    'profile.load': [1.0, 1.0, 1.0],
    'duration': 11.0,
}



TOPICS = {
    '/clock': Clock, 'joint_states': JointState, 'engine_state': EngineState,
    'drivetrain_torques': DrivetrainTorques, 'actuator_state': ActuatorState,
    'actuator_command': ActuatorCommand, 'order_tracks': OrderTrack, '/diagnostics': DiagnosticArray,
}


class Monitor(Node):
    """Counts the messages on every topic of the graph and keeps the order tracks."""

    def __init__(self, **kwargs):
        super().__init__('kdf_run_monitor', **kwargs)
        use_sim_time(self)
        self.counts = {topic: 0 for topic in TOPICS}
        self.tracks = []
        self.last_stamp_ns = 0
        # Wall time at which each engine_state sample arrived, until its command arrives:
        # the end-to-end latency of the loop sim -> controller, as seen from the graph.
        self.arrived = {}
        self.latencies = []
        for topic, kind in TOPICS.items():
            self.create_subscription(kind, topic, lambda msg, topic=topic: self._on_message(topic, msg), 1000)

    def _on_message(self, topic, msg):
        self.counts[topic] += 1
        if topic == 'engine_state':
            self.arrived[stamp_ns(msg.header.stamp)] = time.perf_counter()
        elif topic == 'actuator_command':
            sent = self.arrived.pop(stamp_ns(msg.input_stamp), None)
            if sent is not None:
                self.latencies.append(time.perf_counter() - sent)
        elif topic == 'order_tracks':
            self.tracks.append(msg)
        elif topic == '/clock':
            self.last_stamp_ns = stamp_ns(msg.clock)


def run(args, defaults=None, control=(), progress=True, label='kdf run'):
    """Runs the graph until the sim's scenario ends; returns (exit code, summary dict).
    ``args`` are the process arguments with any ROS arguments, ``defaults`` the sim
    parameter defaults of the scenario (BUILTIN_SCENARIO if None), ``control`` parameters
    the controller must take (they win over the command line)."""
    defaults = BUILTIN_SCENARIO if defaults is None else defaults
    started = time.monotonic()
    bar = []

    def build():
        sim = SimNode(defaults=defaults)
        bar.append(Progress(label, sim.duration or math.inf, 's of sim time', enabled=progress))
        controller = ControlNode(parameter_overrides=list(control)) if control else ControlNode()
        return [sim, controller, AnalysisNode(), Monitor()]

    def finish(nodes, interrupted):
        bar[0].close()
        return summarise(nodes, time.monotonic() - started, interrupted)

    return spin(build, args, done=lambda nodes: nodes[0].finished,
                tick=lambda nodes: bar[0].update(nodes[3].last_stamp_ns * 1e-9), finish=finish)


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
        'messages': dict(monitor.counts),
        'control_mode': control.params['mode'],
        'final_eccentricity': sim.eccentricity.position,
        'final_phase': sim.phase.position,
        'main_order': main_order,
        'tracked_signal': analysis.signal,
        'track_time_s': times,
        'speed_rpm': speed_rpm,
        'crank_main_order_rpm': amplitude_rpm,
        'latency_s': latency_figures(monitor.latencies),
    }


def latency_figures(latencies):
    """Median, 99th percentile and largest of the loop latencies (s), and their count."""
    import numpy as np
    if not latencies:
        return {'count': 0}
    values = np.asarray(latencies)
    return {'count': int(values.size), 'median': float(np.median(values)), 'p99': float(np.percentile(values, 99)),
            'max': float(values.max())}
