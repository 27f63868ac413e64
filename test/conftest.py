"""Test harness: every ROS test gets its own rclpy context on its own ROS domain, with
discovery limited to this machine, and helpers that spin until a condition holds."""
import os
import random

import pytest
from hypothesis import settings

# The fuzz tests run the same examples on every run (a red CI must be reproducible, and main
# never red by chance); deeper searches: HYPOTHESIS_PROFILE=explore.
settings.register_profile('kdf', derandomize=True, database=None, deadline=None)
settings.register_profile('explore', derandomize=False, database=None, deadline=None)
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'kdf'))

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


@pytest.fixture(scope='session')
def table_file(tmp_path_factory):
    """A small real table from kdf table's code (2 speeds x 2 loads), as the mapping its file
    holds: the valid table the table-file error cases change one field of."""
    import numpy as np
    import yaml

    from kdf_control.scheduling.table import build_table, write_table
    from kdf_sim.models.designs import I3_DESIGN
    path = tmp_path_factory.mktemp('table') / 'table.yaml'
    write_table(build_table(I3_DESIGN, np.array([1500.0, 2500.0]), np.array([0.5, 1.0]), points=64,
                            workers=1), path)
    return yaml.safe_load(path.read_text())


def pytest_collection_modifyitems(config, items):
    """With ``-n 2 --dist loadgroup`` (make test): the tests that spin nodes on a domain of
    their own run one at a time on one worker (two graphs at once would share the two cores
    with each other as well as with the other worker's tests); every other module's tests
    stay together on one worker (its module fixtures are computed once)."""
    for item in items:
        uses_ros = {'ros_domain', 'ros_context'} & set(item.fixturenames)
        item.add_marker(pytest.mark.xdist_group('ros' if uses_ros else item.module.__name__))
