"""Linear analysis of a torsional model: eigenfrequencies and mode shapes of the
undamped system linearised about steady rotation at a speed (variable inertias at their
mean, springs at their first-stage stiffness, centrifugal pendulums about their rest angle
with the centrifugal stiffness of the speed, the load's control loop open)."""
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import eigh

if TYPE_CHECKING:  # for the annotation only: this module needs nothing of the assembly
    from kdf_sim.dynamics.assembly import Model


def linear_modes(model: 'Model', rigid_tolerance: float = 1e-6,
                 speed: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(eigenfrequencies in Hz, mode shapes as columns) of the elastic modes at ``speed``
    (rad/s), the rigid body mode left out; shapes normalised to a largest entry of 1. A
    pendulum (mass m, pivot radius R, length r) about its rest angle adds the mass terms
    m (R + r)^2, m (r^2 + R r), m r^2 and the stiffness m R r speed^2 of its own angle
    (its order sqrt(R / r)); at rest it is a rigid-body mode and left out."""
    n = model.n
    mass = np.diag(model.inertia.astype(float))
    for k in range(model.vi_node.size):
        mass[model.vi_node[k], model.vi_node[k]] += model.vi_values[k].mean()
    stiffness = np.zeros((n, n))
    for rotor, v, row in zip(model.pd_rotor, model.pd_dof, model.pd_par, strict=True):
        m, big, small = row[0], row[1], row[2]
        mass[rotor, rotor] += m * (big + small) ** 2
        mass[rotor, v] += m * (small * small + big * small)
        mass[v, rotor] += m * (small * small + big * small)
        mass[v, v] += m * small * small
        stiffness[v, v] += m * big * small * speed ** 2
    for row, i, j in zip(model.sp_par, model.sp_i, model.sp_j, strict=True):
        k = row[0]
        stiffness[i, i] += k
        if j >= 0:
            stiffness[j, j] += k
            stiffness[i, j] -= k
            stiffness[j, i] -= k
    values, vectors = eigh(stiffness, mass)
    scale = max(abs(values).max(), 1.0)
    elastic = values > rigid_tolerance * scale
    omega = np.sqrt(values[elastic])
    shapes = vectors[:, elastic]
    shapes = shapes / shapes[np.argmax(np.abs(shapes), axis=0), np.arange(shapes.shape[1])]
    return omega / (2 * np.pi), shapes
