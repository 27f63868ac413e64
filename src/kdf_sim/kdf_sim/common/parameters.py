"""The parameters of a node as data: one ``ParameterSpec`` per parameter (name, default,
description, range, read-only), declared on the node by ``kdf_sim.ros.parameters.declare``.
Pure Python, so that a node's parameter interface can be listed and checked without ROS."""
from dataclasses import dataclass

Value = bool | int | float | str | list


@dataclass(frozen=True)
class ParameterSpec:
    """One ROS parameter: its type is the default's (a float, an int, a bool, a string, or a
    list of floats or of strings); ``low`` and ``high`` close its range (numbers only)."""

    name: str
    default: Value
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False

    def with_default(self, default: Value) -> 'ParameterSpec':
        """The same parameter with another default, of this one's type."""
        if isinstance(self.default, float) and not isinstance(default, bool):
            default = float(default)
        elif isinstance(self.default, list):
            kind = str if self.default and isinstance(self.default[0], str) else float
            default = [kind(x) for x in default]
        elif isinstance(self.default, str):
            default = str(default)
        return ParameterSpec(self.name, default, self.description, self.low, self.high,
                             self.read_only)


def defaults_applied(specs: list[ParameterSpec], defaults: dict | None) -> list[ParameterSpec]:
    """``specs`` with the defaults of ``defaults`` (by name) in place of their own."""
    defaults = defaults or {}
    return [spec.with_default(defaults[spec.name]) if spec.name in defaults else spec
            for spec in specs]
