"""The adaptive trim closes the loop: with an engine 20 % stronger than the table's model,
the table alone leaves a main-order residual; the trim, fed by the live order tracks,
removes most of it, within its bounded authority."""
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from harness import executor_with, spin_until
from kdf_analysis.nodes.analysis_node import AnalysisNode
from kdf_control.nodes.control_node import ControlNode
from kdf_control.scheduling.table import build_table, write_table
from kdf_msgs.msg import ActuatorCommand, OrderTrack
from kdf_sim.common.units import RPM
from kdf_sim.models.designs import I3_DESIGN
from kdf_sim.nodes.sim_node import SimNode
from kdf_sim.ros.messages import stamp_ns

DURATION = 5.0


@pytest.fixture(scope='module')
def table_file(tmp_path_factory):
    path = tmp_path_factory.mktemp('table') / 'table.yaml'
    write_table(build_table(I3_DESIGN, [2000.0, 2500.0, 3000.0], [0.5, 1.0], points=180,
                            workers=1), path)
    return path


def run(context, table_file, trim):
    sim = SimNode(context=context, defaults={'duration': DURATION, 'profile.speed_rpm': [2500.0],
                                             'engine_gain': 1.2})
    control = ControlNode(context=context, parameter_overrides=[
        Parameter('mode', value='lookup'), Parameter('table_file', value=str(table_file)),
        Parameter('trim.enabled', value=trim)])
    analysis = AnalysisNode(context=context)
    probe = Node('kdf_test_probe', context=context)
    tracks, commands = [], []
    probe.create_subscription(OrderTrack, 'order_tracks', tracks.append, 1000)
    probe.create_subscription(ActuatorCommand, 'actuator_command', commands.append, 10000)
    with executor_with(context, sim, control, analysis, probe) as executor:
        assert spin_until(executor, lambda: sim.finished, timeout=120)
        spin_until(executor, lambda: False, timeout=0.3)
    late = [t.amplitudes[0] for t in tracks if stamp_ns(t.header.stamp) * 1e-9 > DURATION - 1.0]
    return np.mean(late) / RPM, commands[-1]


def test_trim_recovers_an_engine_unlike_the_table(ros_context, table_file):
    without, command_without = run(ros_context, table_file, trim=False)
    with_trim, command = run(ros_context, table_file, trim=True)
    assert command_without.eccentricity_trim == 0.0
    # More e for a stronger engine, within its authority.
    assert 0.0 < command.eccentricity_trim <= 0.0005
    assert abs(command.phase_trim) <= 0.2
    assert with_trim < 0.25 * without  # at least 12 dB more of the main order removed
