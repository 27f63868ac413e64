"""ROS parameters of the kdf nodes: a node's ``ParameterSpec`` list declared in one call,
validation when a parameter is set and its effects after, sim time, and the check that every
parameter given names one that a node declares."""
import difflib
import math

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.parameter import Parameter

from kdf_sim.common.parameters import ParameterSpec, defaults_applied
from kdf_sim.common.validation import InputError


def use_sim_time(node):
    """Puts a node on sim time: the graph's time comes from the sim (or a replayed bag)
    on /clock, never from the wall clock."""
    node.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of a spec: its type, read-only flag and closed range."""
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if isinstance(spec.default, list):
        strings = bool(spec.default) and isinstance(spec.default[0], str)
        d.type = (ParameterType.PARAMETER_STRING_ARRAY if strings
                  else ParameterType.PARAMETER_DOUBLE_ARRAY)
    if spec.low is not None or spec.high is not None:
        if isinstance(spec.default, int) and not isinstance(spec.default, bool):
            d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                            step=1)]
        else:
            low = -math.inf if spec.low is None else spec.low
            high = math.inf if spec.high is None else spec.high
            d.floating_point_range = [
                FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    return d


def declare(node, specs, defaults=None):
    """Declares every spec on ``node`` (with ``defaults``, by name, in place of the specs'
    own; values given on the command line or in a parameter file still win) and returns
    {name: value}."""
    return {spec.name: node.declare_parameter(spec.name, spec.default, descriptor(spec)).value
            for spec in defaults_applied(specs, defaults)}


def watch(node, values, validate=None, apply=None):
    """Keeps ``values`` (from ``declare``) current as parameters are set at run time.

    ``validate(changed) -> reason or None`` sees all values with the new ones and may refuse
    them (ROS reserves the on-set callback for that); ``apply(names, values)`` makes their
    effects once they are set (the post-set callback)."""
    def on_set(parameters):
        changed = dict(values)
        changed.update({p.name: p.value for p in parameters if p.name in values})
        reason = validate(changed) if validate is not None else None
        return SetParametersResult(successful=reason is None, reason=reason or '')

    def after_set(parameters):
        names = {p.name for p in parameters if p.name in values}
        values.update({p.name: p.value for p in parameters if p.name in values})
        if names and apply is not None:
            apply(names, values)

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(after_set)


def check_overrides(nodes):
    """InputError for a parameter given on the command line or in a parameter file that no
    node of the process declares: ROS would ignore it silently, and a typo (``real_time_factr``)
    would leave the default in force unnoticed."""
    # rclpy keeps the resolved overrides (from -p and --params-file) of each node here only.
    declared = set().union(*(node._parameters for node in nodes))
    for node in nodes:
        for name in sorted(set(node._parameter_overrides) - declared):
            close = difflib.get_close_matches(name, sorted(node._parameters), n=1)
            hint = f'; did you mean {close[0]}?' if close else ''
            raise InputError(f'{node.get_name()}:{name}',
                             f'is not a parameter of {node.get_name()}{hint}')
