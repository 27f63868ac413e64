"""Test harness: every ROS test gets its own rclpy context on its own ROS domain, with
discovery limited to this machine, and helpers that spin until a condition holds."""
import os
import random

import pytest

# Before rclpy creates any participant: discovery on localhost only.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


@pytest.fixture
def ros_domain():
    """A ROS domain id no other test process holds (reserved through domain_coordinator)."""
    import domain_coordinator
    rng = random.Random()
    with domain_coordinator.domain_id(selector=lambda: rng.randint(1, 100)) as domain:
        yield domain


@pytest.fixture
def ros_context(ros_domain, tmp_path):
    """An initialised rclpy Context of its own on the test's domain (no signal handlers)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    os.environ['ROS_LOG_DIR'] = str(tmp_path / 'ros_log')
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain,
               signal_handler_options=SignalHandlerOptions.NO)
    yield context
    rclpy.try_shutdown(context=context)
