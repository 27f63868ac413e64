"""The parameter file of each node (src/<package>/config/<executable>.yaml, installed into
share/<package>/config/) holds every parameter the node declares, with the default and type the
node declares: it is the text tools/node_config.py writes from the declarations, rcl reads it
(--ros-args --params-file) into exactly those parameters and values for the node of that name,
and kdf's own check of ROS arguments accepts it for that node."""
import ast
import importlib.util
from pathlib import Path

import pytest
from test_package_xml import PYTHON_PACKAGES, console_scripts

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location('node_config', ROOT / 'tools' / 'node_config.py')
node_config = importlib.util.module_from_spec(spec)
spec.loader.exec_module(node_config)
NODES = list(node_config.nodes())
IDS = [executable for _, executable, _, _ in NODES]
BUILT_IN = {'use_sim_time', 'start_type_description_service'}


def ros_type(value):
    from rclpy.parameter import Parameter
    kinds = {bool: 'BOOL', int: 'INTEGER', float: 'DOUBLE', str: 'STRING'}
    if isinstance(value, list):
        return getattr(Parameter.Type, kinds[type(value[0])] + '_ARRAY')
    return getattr(Parameter.Type, kinds[type(value)])


def declared_name(package, module, class_name):
    """The name a node class gives its node: the first argument of its super().__init__."""
    path = ROOT / 'src' / package / Path(*module.split('.')).with_suffix('.py')
    tree = ast.parse(path.read_text())
    node_class = next(node for node in tree.body
                      if isinstance(node, ast.ClassDef) and node.name == class_name)
    for node in ast.walk(node_class):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr == '__init__' and node.args):
            return node.args[0].value
    raise AssertionError(f'{class_name} names no node')


def test_every_node_executable_has_its_file_and_every_file_its_node():
    executables = {(package, executable) for package in PYTHON_PACKAGES
                   for executable in console_scripts(package) if executable.endswith('_node')}
    configured = {(package, executable) for package, executable, _, _ in NODES}
    assert executables == configured
    files = {(path.parts[-3], path.stem) for path in ROOT.glob('src/*/config/*')}
    assert files == configured


def test_the_files_are_what_the_declarations_give():
    stale = [str(node_config.config_path(package, executable).relative_to(ROOT))
             for package, executable, node_name, specs in NODES
             if not node_config.config_path(package, executable).is_file()
             or node_config.config_path(package, executable).read_text()
             != node_config.render(package, executable, node_name, specs)]
    assert not stale, f'out of date: {stale}; write them anew: .venv/bin/python ' \
                      'tools/node_config.py'


def test_each_file_names_the_node_its_class_creates():
    from kdf_analysis.app.node import NODES as CLASSES
    from kdf_analysis.app.node import SPECS
    for name, (module, class_name) in CLASSES.items():
        assert declared_name(module.split('.')[0], module, class_name) == SPECS[name][0]


@pytest.mark.parametrize(('package', 'executable', 'node_name', 'specs'), NODES, ids=IDS)
def test_rcl_reads_the_file_into_the_declared_parameters(package, executable, node_name, specs,
                                                         ros_domain):
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from kdf_sim.ros.arguments import check
    path = node_config.config_path(package, executable)
    args = ['--ros-args', '--params-file', str(path)]
    check(args, {node_name: [spec.name for spec in specs]})
    context = Context()
    rclpy.init(args=args, context=context, domain_id=ros_domain,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = Node(node_name, context=context, start_parameter_services=False,
                    enable_rosout=False, automatically_declare_parameters_from_overrides=True)
        read = {name: parameter for name, parameter in node.get_parameters_by_prefix('').items()
                if name not in BUILT_IN}
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert sorted(read) == sorted(spec.name for spec in specs)
    for spec in specs:
        value = read[spec.name].value
        assert (list(value) if isinstance(spec.default, list) else value) == spec.default, spec
        assert read[spec.name].type_ == ros_type(spec.default), spec
