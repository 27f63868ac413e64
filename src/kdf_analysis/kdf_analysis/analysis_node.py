"""Analysis node: live order tracking of one joint signal of ``joint_states``, published
on ``order_tracks`` once per completed angle window."""
import math

from diagnostic_msgs.msg import DiagnosticArray
from kdf_msgs.msg import OrderTrack
from kdf_sim.validation import InputError
from kdf_sim.rosutil import DOUBLE_ARRAY, OK, WARN, descriptor, diagnostic, node_main, stamp_ns, time_msg, \
    use_sim_time
from rclpy.node import Node
from sensor_msgs.msg import JointState

from .orders import OrderTracker

UNITS = {'position': 'rad', 'velocity': 'rad/s', 'effort': 'N m'}


class AnalysisNode(Node):
    def __init__(self, **kwargs):
        super().__init__('kdf_analysis', **kwargs)
        use_sim_time(self)
        self.joint = self.declare_parameter(
            'joint', 'crankshaft', descriptor('Joint of joint_states whose signal is tracked', read_only=True)).value
        self.field = self.declare_parameter(
            'field', 'velocity', descriptor('Tracked field: position, velocity or effort', read_only=True)).value
        self.angle_joint = self.declare_parameter(
            'angle_joint', '', descriptor('Joint whose position is the shaft angle (empty: the tracked joint)',
                                          read_only=True)).value or self.joint
        orders = self.declare_parameter(
            'orders', [1.5, 3.0], descriptor('Tracked orders (1)', read_only=True, kind=DOUBLE_ARRAY)).value
        window = self.declare_parameter(
            'window_angle', 4.0 * math.pi,
            descriptor('Window length in shaft angle (rad); 4 pi = one four-stroke cycle', 0.1, 1000.0,
                       read_only=True)).value
        hop = self.declare_parameter(
            'hop_angle', 2.0 * math.pi,
            descriptor('Shaft angle between window starts (rad), at most window_angle', 0.1, 1000.0,
                       read_only=True)).value
        if self.field not in UNITS:
            raise InputError('field', f'{self.field!r} is not one of {sorted(UNITS)}')
        self.tracker = OrderTracker(list(orders), window, min(hop, window))
        self.signal = f'joint_states/{self.joint}/{self.field}'
        self.skipped = 0
        self.last_stamp_ns = None
        self.track_pub = self.create_publisher(OrderTrack, 'order_tracks', 100)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(JointState, 'joint_states', self._on_joints, 1000)

    def _on_joints(self, msg):
        t_ns = stamp_ns(msg.header.stamp)
        try:
            i = msg.name.index(self.joint)
            j = msg.name.index(self.angle_joint)
            value = getattr(msg, self.field)[i]
            angle = msg.position[j]
        except (ValueError, IndexError):
            self.skipped += 1
            self.diagnostics_pub.publish(diagnostic(
                self, WARN, f'joint_states without {self.field} of {self.joint!r} and position of '
                            f'{self.angle_joint!r}: sample skipped', {'skipped': self.skipped},
                stamp=msg.header.stamp))
            return
        if self.last_stamp_ns is not None and t_ns < self.last_stamp_ns:
            self.diagnostics_pub.publish(diagnostic(self, OK, 'time jumped back: tracking restarted',
                                                    stamp=msg.header.stamp))
        self.last_stamp_ns = t_ns
        for estimate in self.tracker.feed(t_ns * 1e-9, angle, value):
            self.track_pub.publish(self._message(estimate))

    def _message(self, e):
        msg = OrderTrack(signal=self.signal, unit=UNITS[self.field], speed=e.speed, window_angle=e.window_angle,
                         window_duration=e.window_duration, overall_level=e.overall_level)
        msg.header.stamp = time_msg(round(e.time * 1e9))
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
