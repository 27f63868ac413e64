"""Linear analysis of a torsional model: eigenfrequencies and mode shapes of the
undamped system linearised about rest (variable inertias at their mean, springs at their
first-stage stiffness, the load's control loop open)."""
import numpy as np
from scipy.linalg import eigh


def linear_modes(model, rigid_tolerance=1e-6):
    """(eigenfrequencies in Hz, mode shapes as columns) of the elastic modes, the rigid
    body mode left out; shapes normalised to a largest entry of 1."""
    n = model.n
    mass = model.inertia.copy()
    for k in range(model.vi_node.size):
        mass[model.vi_node[k]] += model.vi_values[k].mean()
    stiffness = np.zeros((n, n))
    for row, i, j in zip(model.sp_par, model.sp_i, model.sp_j):
        k = row[0]
        stiffness[i, i] += k
        if j >= 0:
            stiffness[j, j] += k
            stiffness[i, j] -= k
            stiffness[j, i] -= k
    values, vectors = eigh(stiffness, np.diag(mass))
    scale = max(abs(values).max(), 1.0)
    elastic = values > rigid_tolerance * scale
    omega = np.sqrt(values[elastic])
    shapes = vectors[:, elastic]
    shapes = shapes / shapes[np.argmax(np.abs(shapes), axis=0), np.arange(shapes.shape[1])]
    return omega / (2 * np.pi), shapes
