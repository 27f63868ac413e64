"""The sim's ``project`` parameter: the powertrain of a project file (engine, crankshaft, KDF,
actuators, driveline and load) in the simulation and in a real node."""
import pytest
import yaml
from rclpy.parameter import Parameter

from harness import executor_with, spin_until
from kdf_sim.common.config import load_config
from kdf_sim.common.validation import InputError
from kdf_sim.nodes.sim_node import SimNode
from kdf_sim.project.builtins import PROJECTS
from kdf_sim.runtime.parameters import PARAMETERS, build_simulation, resolved


def values(**changed):
    v = {spec.name: spec.default for spec in PARAMETERS}
    v.update({k.replace('__', '.'): x for k, x in changed.items()})
    return v


def test_a_project_gives_the_engine_and_its_kdf():
    sim = build_simulation(resolved(values(project='i4_2l0_turbo_diesel')))
    assert sim.engine.name == 'i4_2l0_turbo_diesel'
    assert sim.engine.main_order == 2.0
    assert sim.model.kdf.design.geometry.ratio == 2.0


def test_what_the_project_gives_is_not_also_a_parameter():
    with pytest.raises(InputError, match='^engine: comes from the project parameter'):
        build_simulation(resolved(values(project='i4_2l0_turbo_diesel', engine='harmonic')))
    with pytest.raises(InputError, match='^project: '):
        build_simulation(resolved(values(project='no_such_project')))


def test_a_lumped_crankshaft_carries_the_device():
    sim = build_simulation(resolved(values(project='mendes2008_6cyl', device='smf')))
    names = list(sim.model.names)
    # The nine inertias, the last (the flywheel end) the node the device sits on.
    assert names[:8] == ['pulley', 'gear', 'cyl1', 'cyl2', 'cyl3', 'cyl4', 'cyl5', 'cyl6']
    assert names[8] == 'crankshaft'
    sim.advance(0.01)
    assert sim.sample().speed > 0


def test_the_node_runs_a_users_project_file(ros_context, tmp_path):
    data = load_config(str(PROJECTS / 'i4_2l0_turbo_diesel.yaml'))
    data['name'] = 'mine'
    data['engine']['bore'] = 0.084
    mine = tmp_path / 'mine.yaml'
    mine.write_text(yaml.safe_dump(data))
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter('project', value=str(mine)), Parameter('duration', value=0.05)])
    with executor_with(ros_context, sim) as executor:
        assert spin_until(executor, lambda: sim.finished, timeout=30)
    assert sim.simulation.engine.name == 'mine'
    assert sim.simulation.engine.cylinder.bore == 0.084
