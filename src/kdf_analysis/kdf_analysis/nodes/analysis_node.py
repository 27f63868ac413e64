"""Analysis node: live order tracking of one joint signal of ``joint_states`` (a JointState a
sample) or of ``sample_blocks`` (blocks of samples of every channel, ``input``), published on
``order_tracks`` once per completed angle window. The signal is picked and its angle
unwrapped by ``kdf_analysis.orders.joints`` (out of blocks through
``kdf_analysis.bags.blocks``), tracked by ``kdf_analysis.orders.tracker``."""
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from kdf_analysis.bags.blocks import BlockSamples, block_stamps_ns
from kdf_analysis.orders.joints import INVALID_SAMPLE, UNITS, JointPick, JointSamples, Outcome
from kdf_analysis.orders.tracker import OrderTracker
from kdf_msgs.msg import OrderTrack, SampleBlock
from kdf_sim.common.parameters import ParameterSpec
from kdf_sim.common.units import CYCLE, REVOLUTION, RPM
from kdf_sim.common.validation import InputError, shown
from kdf_sim.ros.messages import OK, WARN, diagnostic, stamp_ns, time_msg
from kdf_sim.ros.parameters import declare, watch
from kdf_sim.ros.spin import node_main

# The earliest and the latest builtin_interfaces/Time (ns).
FIRST_STAMP_NS = -2 ** 31 * 1_000_000_000
LAST_STAMP_NS = (2 ** 31 - 1) * 1_000_000_000 + 999_999_999

INPUTS = ('joint_states', 'sample_blocks')
NANOSECONDS = 1_000_000_000

PARAMETERS = [
    ParameterSpec('input', 'joint_states',
                  'Samples from joint_states (sensor_msgs/JointState, a message a sample) or '
                  'sample_blocks (kdf_msgs/SampleBlock: many samples a message)', read_only=True),
    ParameterSpec('joint', 'crankshaft', 'Joint of joint_states whose signal is tracked',
                  read_only=True),
    ParameterSpec('field', 'velocity', 'Tracked field: position, velocity or effort',
                  read_only=True),
    ParameterSpec('angle_joint', '',
                  'Joint whose position is the shaft angle (empty: the tracked joint)',
                  read_only=True),
    ParameterSpec('angle_from_speed', False,
                  "Integrate the angle joint's velocity for the shaft angle (no position; phases "
                  'refer to the first sample)', read_only=True),
    ParameterSpec('orders', [1.5, 3.0], 'Tracked orders (1)', read_only=True),
    ParameterSpec('window_angle', CYCLE,
                  'Window length in shaft angle (rad); 4 pi = one four-stroke cycle', 0.1, 1000.0,
                  read_only=True),
    ParameterSpec('hop_angle', REVOLUTION,
                  'Shaft angle between window starts (rad), at most window_angle', 0.1, 1000.0,
                  read_only=True),
    ParameterSpec('min_speed_rpm', 300.0,
                  'Windows slower than this are not published, only reported (rpm)',
                  0.0, 20000.0),
]


class AnalysisNode(Node):
    def __init__(self, **kwargs):
        super().__init__('kdf_analysis', **kwargs)
        # Every time of this node is a stamp of the samples it tracks: it needs no clock, and
        # leaving /clock alone halves the messages it takes at a 10 kHz input.
        self.params = declare(self, PARAMETERS)
        p = self.params
        self.joint, self.field = p['joint'], p['field']
        self.angle_joint = p['angle_joint'] or self.joint
        self.angle_from_speed = p['angle_from_speed']
        self.min_speed = p['min_speed_rpm'] * RPM
        if self.field not in UNITS:
            raise InputError('field', f'{shown(self.field)} is not one of {sorted(UNITS)}')
        if p['input'] not in INPUTS:
            raise InputError('input', f'{shown(p["input"])} is not one of {", ".join(INPUTS)}')
        window = p['window_angle']
        self.tracker = OrderTracker(list(p['orders']), window, min(p['hop_angle'], window))
        pick = JointPick(self.joint, self.field, self.angle_joint, self.angle_from_speed)
        self.samples = JointSamples(pick, self.angle_from_speed)
        self.blocks = BlockSamples(pick)
        # The signal's name whatever brings it: the trim asks for it by this name.
        self.signal = f'joint_states/{self.joint}/{self.field}'
        self.received = 0
        self.tracks = 0
        self.skipped = 0
        self.invalid = 0
        self.slow = 0
        self.lost = 0  # samples a gap between blocks shows lost
        self.next_index = None  # the first sample of the block expected next
        # problem -> sim time of its last report (reports at most 1 Hz each)
        self.last_report_ns = {}
        watch(self, p, apply=self._apply_parameters)
        self.track_pub = self.create_publisher(OrderTrack, 'order_tracks', 100)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # Deep queues: a 10 kHz stream rides out the node's pauses (a window's transform, GC).
        if p['input'] == 'sample_blocks':
            self.create_subscription(SampleBlock, 'sample_blocks', self._on_block, 1000)
        else:
            self.create_subscription(JointState, 'joint_states', self._on_joints, 10000)

    def _apply_parameters(self, names, values):
        if 'min_speed_rpm' in names:
            self.min_speed = values['min_speed_rpm'] * RPM

    def _on_joints(self, msg):
        stamp = msg.header.stamp
        t_ns = stamp_ns(stamp)
        if self._take(msg, stamp.sec, stamp.nanosec, t_ns, stamp):
            self._report('status', OK, 'tracking', t_ns, stamp)

    def _on_block(self, msg):
        count, t_ns = msg.count, stamp_ns(msg.header.stamp)
        picked = self.blocks.picked(msg.channels, count, msg.samples)
        stamps = (block_stamps_ns(t_ns, msg.sample_period, count)
                  if picked is not None and math.isfinite(msg.sample_period)
                  and msg.sample_period > 0 and t_ns >= 0 else None)
        if stamps is None or (count and stamps[-1] > LAST_STAMP_NS):
            self.received += count
            self.skipped += count
            self._report('block', WARN, f'sample_blocks without channels '
                                        f'{shown(self.blocks.channels[0])} and '
                                        f'{shown(self.blocks.channels[1])}, with samples that '
                                        'are not channels x count or a bad stamp or '
                                        'sample_period: block skipped', t_ns)
            return
        if self.next_index is not None and msg.first_index > self.next_index:
            self.lost += msg.first_index - self.next_index
        self.next_index = msg.first_index + count
        tracked, take = False, self._take
        sec, nanosec = np.divmod(stamps, NANOSECONDS)
        for s, n, t, sample in zip(sec.tolist(), nanosec.tolist(), stamps.tolist(),
                                   self.blocks.samples(*picked), strict=True):
            tracked = take(sample, s, n, t) or tracked
        if tracked:
            self._report('status', OK, 'tracking', int(stamps[-1]))

    def _take(self, msg, sec, nanosec, t_ns, stamp=None):
        """One sample (a JointState, or one of a block) stamped ``sec``, ``nanosec``:
        ``t_ns`` in ns, ``stamp`` the message's own Time if it has one. Whether it was
        tracked."""
        self.received += 1
        outcome, sample = self.samples.take(msg, sec, nanosec)
        if outcome is Outcome.MISSING:
            self.skipped += 1
            self._report('missing', WARN, f'joint_states without {self.field} of '
                                          f'{shown(self.joint)} and position of '
                                          f'{shown(self.angle_joint)}: sample skipped', t_ns,
                         stamp)
            return False
        if outcome is Outcome.INVALID:
            self.invalid += 1
            self._report('invalid', WARN, f'{shown(self.signal, quote=False)}: a sample with '
                                          f'{INVALID_SAMPLE} skipped', t_ns, stamp)
            return False
        if outcome is Outcome.RESTARTED:
            self.last_report_ns.clear()
            self._report('jump', OK, 'time jumped back: tracking restarted', t_ns, stamp)
        for estimate in self.tracker.feed_sample(*sample):
            if not estimate.speed >= self.min_speed:
                self.slow += 1
                self._report('slow', WARN, f'{shown(self.signal, quote=False)}: window at '
                                           f'{estimate.speed / RPM:.0f} rpm, below min_speed_rpm: '
                                           'not published', t_ns, stamp)
                continue
            self.track_pub.publish(self._message(estimate))
            self.tracks += 1
        return True

    def _report(self, problem, level, message, t_ns, stamp=None):
        """A diagnostic, at most once per second of sim time (``t_ns``) for each kind of
        problem (and for the status with the counts)."""
        last = self.last_report_ns.get(problem)
        if last is not None and 0 <= t_ns - last < 1_000_000_000:
            return
        self.last_report_ns[problem] = t_ns
        self.diagnostics_pub.publish(diagnostic(
            self, level, message, {'received': self.received, 'tracks': self.tracks,
                                   'skipped': self.skipped, 'invalid': self.invalid,
                                   'slow_windows': self.slow, 'lost': self.lost},
            stamp=stamp if stamp is not None else time_msg(t_ns)))

    def log_counts(self):
        self.get_logger().info(f'{self.received} samples received, {self.tracks} order tracks '
                               f'published, {self.skipped} skipped, {self.invalid} invalid, '
                               f'{self.slow} slow windows, {self.lost} lost between blocks')

    def _message(self, e):
        msg = OrderTrack(signal=self.signal, unit=UNITS[self.field], speed=e.speed,
                         window_angle=e.window_angle, window_duration=e.window_duration,
                         overall_level=e.overall_level)
        # The window's centre lies within its samples' stamps, but as a float it may round
        # past the first or last one a Time holds.
        t_ns = min(max(round(e.time * 1e9), FIRST_STAMP_NS), LAST_STAMP_NS)
        msg.header.stamp = time_msg(t_ns)
        msg.orders = e.orders.tolist()
        msg.amplitudes = e.amplitudes.tolist()
        msg.phases = e.phases.tolist()
        msg.amplitude_uncertainties = e.amplitude_uncertainties.tolist()
        msg.phase_uncertainties = e.phase_uncertainties.tolist()
        return msg


def main(args=None):
    node_main(AnalysisNode, args)


if __name__ == '__main__':
    main()
