"""A crankshaft as a chain of lumped inertias (pulley .. flywheel) joined by shafts, with the
node each cylinder acts on, and the damping of its nodes and shafts. SI units.

The throw inertias of published crankshaft data are each throw's total mean inertia, its
oscillating masses included (``inertias_include_masses``): the model keeps their variable
part ``m x'^2`` and takes its mean off the constant part."""
from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh_tridiagonal

from kdf_sim.common.validation import InputError, in_range, integer

# Physical ranges: a pulley of a small engine to a ship's flywheel, a shaft's torsional
# stiffness up to a ship's crankshaft.
INERTIA = (1e-6, 1e5)  # kg m^2
STIFFNESS = (1.0, 1e11)  # N m/rad
DAMPING = 1e6  # N m s/rad
RELATIVE = 1.0  # s: c / k, N m s/rad per N m/rad
LOSS = 1.0  # a loss factor above 1 is no structure's
MAX_NODES = 200


@dataclass(frozen=True)
class Crankshaft:
    """``names`` (pulley .. flywheel), ``inertias`` (kg m^2, each throw's total mean inertia
    unless ``inertias_include_masses`` is False: then the mean of the oscillating masses'
    ``m x'^2`` and the rotating masses' ``m r^2`` are added), ``stiffnesses`` (N m/rad) of the
    shafts between consecutive nodes, ``throws`` (the node of each cylinder, cylinder 1
    first), ``node_damping`` (N m s/rad per node, absolute; default none), and the shafts'
    damping as at most one of ``shaft_damping`` (N m s/rad per shaft), ``relative_damping``
    (c = ratio k, s) or ``loss_factor`` (c = eta k / omega at each harmonic's frequency
    omega)."""
    names: tuple[str, ...]
    inertias: tuple[float, ...]
    stiffnesses: tuple[float, ...]
    throws: tuple[int, ...]
    node_damping: tuple[float, ...] | None = None
    shaft_damping: tuple[float, ...] | None = None
    relative_damping: float | None = None
    loss_factor: float | None = None
    inertias_include_masses: bool = True

    def __post_init__(self):
        names = _sequence('crankshaft.names', self.names, 2, MAX_NODES)
        n = len(names)
        for i, name in enumerate(names):
            if not isinstance(name, str) or not name or name != name.strip():
                raise InputError(f'crankshaft.names[{i}]', 'must be a non-empty name')
            if name in names[:i]:
                raise InputError(f'crankshaft.names[{i}]', f'{name!r} is named twice')
        set_ = object.__setattr__  # frozen: the checked values replace the given ones
        set_(self, 'names', tuple(names))
        set_(self, 'inertias', _values('crankshaft.inertia', self.inertias, n, *INERTIA,
                                       'kg m^2'))
        set_(self, 'stiffnesses', _values('crankshaft.stiffness', self.stiffnesses, n - 1,
                                          *STIFFNESS, 'N m/rad'))
        throws = _sequence('crankshaft.throws', self.throws, 1, 10 * MAX_NODES)
        set_(self, 'throws', tuple(integer(f'crankshaft.throws[{k}]', t, 0, n - 1, 'node index')
                                   for k, t in enumerate(throws)))
        node_damping = (0.0,) * n if self.node_damping is None else self.node_damping
        set_(self, 'node_damping', _values('crankshaft.node_damping', node_damping, n, 0.0,
                                           DAMPING, 'N m s/rad'))
        given = [key for key in ('shaft_damping', 'relative_damping', 'loss_factor')
                 if getattr(self, key) is not None]
        if len(given) > 1:
            raise InputError(f'crankshaft.{given[1]}',
                             f'the shafts\' damping is given once: {given[0]} or {given[1]}')
        if self.shaft_damping is not None:
            set_(self, 'shaft_damping', _values('crankshaft.shaft_damping', self.shaft_damping,
                                                n - 1, 0.0, DAMPING, 'N m s/rad'))
        if self.relative_damping is not None:
            set_(self, 'relative_damping', in_range('crankshaft.relative_damping',
                                                    self.relative_damping, 0.0, RELATIVE, 's'))
        if self.loss_factor is not None:
            set_(self, 'loss_factor', in_range('crankshaft.loss_factor', self.loss_factor,
                                               0.0, LOSS))
        if not isinstance(self.inertias_include_masses, bool):
            raise InputError('crankshaft.inertias_include_masses', 'must be true or false')

    def shaft_names(self) -> tuple[str, ...]:
        """The shafts' names, ``upstream-downstream``."""
        return tuple(f'{a}-{b}' for a, b in zip(self.names[:-1], self.names[1:], strict=True))

    def natural_frequencies(self) -> np.ndarray:
        """The undamped chain's elastic natural frequencies, free at both ends (rad/s), of its
        given inertias."""
        k = np.asarray(self.stiffnesses)
        scale = 1.0 / np.sqrt(np.asarray(self.inertias))
        # M^-1/2 K M^-1/2 of the chain: tridiagonal.
        diagonal = np.concatenate([k, [0.0]]) + np.concatenate([[0.0], k])
        values = eigh_tridiagonal(diagonal * scale ** 2, -k * scale[:-1] * scale[1:],
                                  eigvals_only=True)
        return np.sqrt(np.clip(values[1:], 0.0, None))

    def viscous_damping(self, frequency: float) -> tuple[float, ...]:
        """Each shaft's viscous damping (N m s/rad) at ``frequency`` (rad/s, > 0): a loss
        factor's ``eta k / frequency``."""
        if self.shaft_damping is not None:
            return self.shaft_damping
        if self.relative_damping is not None:
            return tuple(self.relative_damping * k for k in self.stiffnesses)
        if self.loss_factor is not None:
            return tuple(self.loss_factor * k / frequency for k in self.stiffnesses)
        return (0.0,) * len(self.stiffnesses)


def _sequence(field, value, low, high):
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        raise InputError(field, 'must be a list')
    if not low <= len(value) <= high:
        raise InputError(field, f'must hold {low} to {high} entries, got {len(value)}')
    return list(value)


def _values(field, value, count, low, high, unit):
    values = _sequence(field, value, count, count)
    return tuple(in_range(f'{field}[{k}]', v, low, high, unit) for k, v in enumerate(values))


def __getattr__(name: str) -> object:
    # MENDES_CRANKSHAFT: the crankshaft of the built-in project mendes2008_6cyl (Mendes,
    # Meirelles and Zampieri 2008; kdf_sim/data/opentorsion_ice/README.md), read at first use.
    if name == 'MENDES_CRANKSHAFT':
        from kdf_sim.project.builtins import load_project
        return load_project('mendes2008_6cyl').crankshaft()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
