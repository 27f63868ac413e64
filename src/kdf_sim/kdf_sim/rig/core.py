"""Compiled core of the test-rig model (paper Fig. 8): equations of motion and their
fixed-step integration (classical Runge-Kutta, 4th order).

Degrees of freedom: the drive ``theta`` (motor and stand flywheel, ``J_Drive``), the planet
carrier ``phi`` and the planet's absolute angle ``vartheta``; the planet is tied to the carrier
only by the tooth engagement with the fixed center gear, an elastic contact with play, so it
has a degree of freedom of its own. The crank pin ``C = k exp(j phi) + e exp(j vartheta)``
drives the flywheel through the rod; the flywheel angle ``psi(C)`` follows from the closed
loop (rigid rod and joints). The mechanism's equations come from the velocities of its bodies,
each linear in ``(phidot, varthetadot)`` (Kane's form): ``M(q) qddot = Q - sum m J^T b`` with
``b`` the velocity-product part of each body's acceleration.

Mesh deflection along the pitch line ``delta = r_pg vartheta - k phi + r_cg beta`` (zero for
rolling without play); the contact force follows the Modelica ElastoBacklash law: no force
inside the play ``|delta| <= backlash / 2``, outside ``c (delta -+ backlash/2)`` plus damping,
never pulling, with the damping force at most the elastic one (continuous at first contact).

The state is ``[theta, phi, vartheta, thetadot, phidot, varthetadot, filtered speed,
controller integral, time, motor work, dissipated energy]``; the speed controller is a PI on
the low-pass filtered drive speed with a torque limit (integration stops while saturated
in the direction of the error). Every quantity is SI."""
import math

import numpy as np
from numba import njit

# Parameter vector layout.
(J_DRIVE, DRIVE_DAMPING, KP, KI, TORQUE_LIMIT, FILTER_HZ, K_COUPLING, D_COUPLING,
 J_CARRIER, I_PLANET, M_PIN, I_FLYWHEEL, M_ROD, I_ROD, ROD_CENTRE, R_PG, ARM, CRANK, ROD, BRANCH,
 ECCENTRICITY, MESH_OFFSET, MESH_K, MESH_D, BACKLASH, CARRIER_DAMPING, CARRIER_FRICTION,
 SLIP_SPEED, FLYWHEEL_DAMPING, REF_SPEED, REF_SLOPE, REF_TIME) = range(32)
PARAMETERS = 32
# State layout.
(THETA, PHI, PLANET, W_THETA, W_PHI, W_PLANET, FILTERED, INTEGRAL, TIME, WORK_MOTOR,
 DISSIPATED) = range(11)
STATE = 11
# Outputs of ``measure``.
(OUT_TORQUE_SENSOR, OUT_ROD_FORCE, OUT_CARRIER_ANGLE, OUT_CARRIER_SPEED, OUT_STAND_ACCELERATION,
 OUT_STAND_ANGLE, OUT_STAND_SPEED, OUT_FLYWHEEL_ANGLE, OUT_FLYWHEEL_SPEED, OUT_MOTOR_TORQUE,
 OUT_MESH_DEFLECTION, OUT_PLANET_ANGLE, OUT_SETPOINT, OUT_MESH_FORCE, OUT_PLANET_SPEED) = range(15)
OUTPUTS = 15


@njit(cache=True, error_model='numpy', fastmath=True, inline='always')
def mechanism(p: np.ndarray, phi: float, planet: float, w_phi: float,
              w_planet: float) -> tuple[float, float, float, float, float, float, float, float,
                                        float, complex, complex]:
    """Mass matrix ``(m11, m12, m22)`` of the mechanism in (phi, vartheta), its velocity-product
    forces ``(f1, f2)`` (to be added to the applied forces), the flywheel's partials
    ``psi_phi, psi_planet``, the velocity-product part of its acceleration ``psi_b``, its speed,
    and the pin and flywheel pin positions ``C``, ``D`` (complex, m)."""
    k, e, a, rod = p[ARM], p[ECCENTRICITY], p[CRANK], p[ROD]
    e1 = complex(math.cos(phi), math.sin(phi))
    e2 = complex(math.cos(planet), math.sin(planet))
    c = k * e1 + e * e2
    c_phi = 1j * k * e1
    c_planet = 1j * e * e2
    c_dot = c_phi * w_phi + c_planet * w_planet
    c_b = -k * e1 * w_phi * w_phi - e * e2 * w_planet * w_planet
    # Reciprocals once, multiplications after: divisions dominate the cost of this function.
    rho2 = c.real * c.real + c.imag * c.imag
    inv_rho2 = 1.0 / rho2
    rho = math.sqrt(rho2)
    inv_rho = rho * inv_rho2
    inv_c = c.conjugate() * inv_rho2
    # Flywheel angle psi = arg C + s arccos(u(rho)), u = (a^2 + rho^2 - l^2) / (2 a rho).
    inv_2a = 0.5 / a
    spread = a * a - rod * rod
    u = (spread + rho2) * inv_2a * inv_rho
    root = math.sqrt(max(1.0 - u * u, 1e-300))
    inv_root = 1.0 / root
    du = inv_2a - spread * inv_2a * inv_rho2
    ddu = 2.0 * spread * inv_2a * inv_rho * inv_rho2
    s = p[BRANCH]
    dalpha = -du * inv_root                              # d arccos(u(rho)) / d rho
    ddalpha = -(u * inv_root * inv_root * du * du + ddu) * inv_root
    z_phi = c_phi * inv_c
    z_planet = c_planet * inv_c
    z_dot = c_dot * inv_c
    psi_phi = z_phi.imag + s * dalpha * rho * z_phi.real
    psi_planet = z_planet.imag + s * dalpha * rho * z_planet.real
    w_psi = psi_phi * w_phi + psi_planet * w_planet
    rho_dot = rho * z_dot.real
    zb = c_b * inv_c - z_dot * z_dot
    psi_b = zb.imag + s * (ddalpha * rho_dot * rho_dot
                           + dalpha * (rho_dot * z_dot.real + rho * zb.real))
    d = (a * inv_rho) * c * complex(u, s * root)
    d_phi = 1j * psi_phi * d
    d_planet = 1j * psi_planet * d
    d_b = (1j * psi_b - w_psi * w_psi) * d
    # Rod: centre of mass G between C and D, angle of D - C.
    r = d - c
    r_phi = d_phi - c_phi
    r_planet = d_planet - c_planet
    r_dot = r_phi * w_phi + r_planet * w_planet
    r_b = d_b - c_b
    inv_r = r.conjugate() * (1.0 / (r.real * r.real + r.imag * r.imag))
    th_phi = (r_phi * inv_r).imag
    th_planet = (r_planet * inv_r).imag
    rate = r_dot * inv_r
    th_b = (r_b * inv_r - rate * rate).imag
    g = p[ROD_CENTRE]
    g_phi = c_phi + g * r_phi
    g_planet = c_planet + g * r_planet
    g_b = c_b + g * r_b
    m_pin, fly, m_rod, i_rod = p[M_PIN], p[I_FLYWHEEL], p[M_ROD], p[I_ROD]
    m11 = (p[J_CARRIER] + m_pin * k * k + fly * psi_phi ** 2
           + m_rod * (g_phi.real ** 2 + g_phi.imag ** 2) + i_rod * th_phi ** 2)
    m22 = (p[I_PLANET] + m_pin * e * e + fly * psi_planet ** 2
           + m_rod * (g_planet.real ** 2 + g_planet.imag ** 2) + i_rod * th_planet ** 2)
    m12 = (m_pin * (c_phi.conjugate() * c_planet).real + fly * psi_phi * psi_planet
           + m_rod * (g_phi.conjugate() * g_planet).real + i_rod * th_phi * th_planet)
    f1 = -(m_pin * (c_phi.conjugate() * c_b).real + fly * psi_phi * psi_b
           + m_rod * (g_phi.conjugate() * g_b).real + i_rod * th_phi * th_b)
    f2 = -(m_pin * (c_planet.conjugate() * c_b).real + fly * psi_planet * psi_b
           + m_rod * (g_planet.conjugate() * g_b).real + i_rod * th_planet * th_b)
    return m11, m12, m22, f1, f2, psi_phi, psi_planet, psi_b, w_psi, c, d


@njit(cache=True, error_model='numpy', fastmath=True, inline='always')
def mesh_force(p: np.ndarray, delta: float, rate: float) -> tuple[float, float]:
    """(force N, its dissipative part N) of the tooth contact at deflection ``delta`` (m)."""
    half = 0.5 * p[BACKLASH]
    if delta > half:
        elastic = p[MESH_K] * (delta - half)
        damping = p[MESH_D] * rate
        if elastic + damping <= 0.0:
            return 0.0, -elastic
        damping = min(elastic, damping)
        return elastic + damping, damping
    if delta < -half:
        elastic = p[MESH_K] * (delta + half)
        damping = p[MESH_D] * rate
        if elastic + damping >= 0.0:
            return 0.0, -elastic
        damping = max(elastic, damping)
        return elastic + damping, damping
    return 0.0, 0.0


@njit(cache=True, error_model='numpy', fastmath=True, inline='always')
def motor_torque(p: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """(motor torque N m, unsaturated demand N m, speed error rad/s) of the PI on the filtered
    speed."""
    reference = p[REF_SPEED] + p[REF_SLOPE] * (y[TIME] - p[REF_TIME])
    error = reference - y[FILTERED]
    demand = p[KP] * error + y[INTEGRAL]
    limit = p[TORQUE_LIMIT]
    return min(max(demand, -limit), limit), demand, error


@njit(cache=True, error_model='numpy', fastmath=True, inline='always')
def derivatives(p: np.ndarray, y: np.ndarray,
                out: np.ndarray) -> tuple[float, float, float, float, float, float, complex,
                                          complex, float]:
    """Time derivative of the state ``y`` into ``out``; returns what ``measure`` needs besides:
    (phiddot, varthetaddot, psi_phi, psi_planet, psi_b, psidot, C, D, mesh force)."""
    torque, demand, error = motor_torque(p, y)
    saturated = abs(demand) > p[TORQUE_LIMIT] and demand * error > 0.0
    out[INTEGRAL] = 0.0 if saturated else p[KI] * error
    out[FILTERED] = 2.0 * math.pi * p[FILTER_HZ] * (y[W_THETA] - y[FILTERED])
    twist = y[THETA] - y[PHI]
    twist_rate = y[W_THETA] - y[W_PHI]
    coupling = p[K_COUPLING] * twist + p[D_COUPLING] * twist_rate
    drive_drag = p[DRIVE_DAMPING] * y[W_THETA]
    m11, m12, m22, f1, f2, psi_phi, psi_planet, psi_b, w_psi, c, d = mechanism(
        p, y[PHI], y[PLANET], y[W_PHI], y[W_PLANET])
    delta = p[R_PG] * y[PLANET] - p[ARM] * y[PHI] + p[MESH_OFFSET]
    delta_rate = p[R_PG] * y[W_PLANET] - p[ARM] * y[W_PHI]
    force, mesh_loss = mesh_force(p, delta, delta_rate)
    # Coulomb drag regularised over SLIP_SPEED (an algebraic sigmoid: cheaper than tanh).
    friction = p[CARRIER_FRICTION] * y[W_PHI] / math.sqrt(y[W_PHI] * y[W_PHI]
                                                          + p[SLIP_SPEED] * p[SLIP_SPEED])
    carrier_drag = p[CARRIER_DAMPING] * y[W_PHI] + friction
    # The flywheel's bearing sits on the carrier hub: damping of psi - phi.
    slip = w_psi - y[W_PHI]
    bearing = p[FLYWHEEL_DAMPING] * slip
    q1 = f1 + coupling - carrier_drag + force * p[ARM] - bearing * (psi_phi - 1.0)
    q2 = f2 - force * p[R_PG] - bearing * psi_planet
    inv_det = 1.0 / (m11 * m22 - m12 * m12)
    a_phi = (m22 * q1 - m12 * q2) * inv_det
    a_planet = (m11 * q2 - m12 * q1) * inv_det
    out[THETA] = y[W_THETA]
    out[PHI] = y[W_PHI]
    out[PLANET] = y[W_PLANET]
    out[W_THETA] = (torque - coupling - drive_drag) / p[J_DRIVE]
    out[W_PHI] = a_phi
    out[W_PLANET] = a_planet
    out[TIME] = 1.0
    out[WORK_MOTOR] = torque * y[W_THETA]
    out[DISSIPATED] = (p[D_COUPLING] * twist_rate * twist_rate + drive_drag * y[W_THETA]
                       + carrier_drag * y[W_PHI] + bearing * slip + mesh_loss * delta_rate)
    return a_phi, a_planet, psi_phi, psi_planet, psi_b, w_psi, c, d, force


@njit(cache=True, error_model='numpy', fastmath=True, inline='always')
def rk4_step(p: np.ndarray, y: np.ndarray, h: float, out: np.ndarray, k1: np.ndarray,
             k2: np.ndarray, k3: np.ndarray, k4: np.ndarray, z: np.ndarray) -> None:
    """One RK4 step of ``h`` seconds from ``y`` into ``out``; ``k1`` .. ``k4`` and ``z`` are
    scratch arrays of the state's length."""
    n = y.shape[0]
    derivatives(p, y, k1)
    for i in range(n):
        z[i] = y[i] + 0.5 * h * k1[i]
    derivatives(p, z, k2)
    for i in range(n):
        z[i] = y[i] + 0.5 * h * k2[i]
    derivatives(p, z, k3)
    for i in range(n):
        z[i] = y[i] + h * k3[i]
    derivatives(p, z, k4)
    for i in range(n):
        out[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, error_model='numpy', fastmath=True)
def integrate(p: np.ndarray, y: np.ndarray, h: float, steps: int) -> None:
    """Advances ``y`` in place by ``steps`` RK4 steps of ``h`` seconds."""
    n = y.shape[0]
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    z = np.empty(n)
    new = np.empty(n)
    for _ in range(steps):
        rk4_step(p, y, h, new, k1, k2, k3, k4, z)
        for i in range(n):
            y[i] = new[i]


@njit(cache=True, error_model='numpy', fastmath=True)
def measure(p: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """The rig's signals at state ``y`` into ``out`` (layout OUT_*): the torque-sensor torque
    (the coupling's), the axial rod force (tension positive, from the flywheel's balance with
    the rod's transverse load neglected), carrier angle and speed, the stand flywheel's
    acceleration, angle and speed, the flywheel's angle and speed, the motor torque, the mesh
    deflection, the planet angle, the speed set-point, the mesh force and the planet speed."""
    rates = np.empty(y.shape[0])
    a_phi, a_planet, psi_phi, psi_planet, psi_b, w_psi, c, d, force = derivatives(p, y, rates)
    psi_acc = psi_phi * a_phi + psi_planet * a_planet + psi_b
    unit = (d - c) / abs(d - c)
    lever = (d.conjugate() * unit).imag
    bearing = p[FLYWHEEL_DAMPING] * (w_psi - y[W_PHI])
    torque, _, _ = motor_torque(p, y)
    out[OUT_TORQUE_SENSOR] = (p[K_COUPLING] * (y[THETA] - y[PHI])
                              + p[D_COUPLING] * (y[W_THETA] - y[W_PHI]))
    out[OUT_ROD_FORCE] = -(p[I_FLYWHEEL] * psi_acc + bearing) / lever
    out[OUT_CARRIER_ANGLE] = y[PHI]
    out[OUT_CARRIER_SPEED] = y[W_PHI]
    out[OUT_STAND_ACCELERATION] = rates[W_THETA]
    out[OUT_STAND_ANGLE] = y[THETA]
    out[OUT_STAND_SPEED] = y[W_THETA]
    out[OUT_FLYWHEEL_ANGLE] = math.atan2(d.imag, d.real)
    out[OUT_FLYWHEEL_SPEED] = w_psi
    out[OUT_MOTOR_TORQUE] = torque
    out[OUT_MESH_DEFLECTION] = p[R_PG] * y[PLANET] - p[ARM] * y[PHI] + p[MESH_OFFSET]
    out[OUT_PLANET_ANGLE] = y[PLANET]
    out[OUT_SETPOINT] = p[REF_SPEED] + p[REF_SLOPE] * (y[TIME] - p[REF_TIME])
    out[OUT_MESH_FORCE] = force
    out[OUT_PLANET_SPEED] = y[W_PLANET]


@njit(cache=True, error_model='numpy', fastmath=True)
def record(p: np.ndarray, y: np.ndarray, h: float, every: int, samples: int,
           out: np.ndarray) -> None:
    """``samples`` rows of ``measure`` into ``out``, one every ``every`` RK4 steps (the first
    after the first ``every`` steps); advances ``y``."""
    row = np.empty(OUTPUTS)
    for k in range(samples):
        integrate(p, y, h, every)
        measure(p, y, row)
        for i in range(OUTPUTS):
            out[k, i] = row[i]


@njit(cache=True, error_model='numpy', fastmath=True)
def kinetic_and_potential(p: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(kinetic J, potential J) energy of the state: for the energy balance."""
    m11, m12, m22, f1, f2, psi_phi, psi_planet, psi_b, w_psi, c, d = mechanism(
        p, y[PHI], y[PLANET], y[W_PHI], y[W_PLANET])
    kinetic = 0.5 * p[J_DRIVE] * y[W_THETA] ** 2 + 0.5 * (
        m11 * y[W_PHI] ** 2 + 2.0 * m12 * y[W_PHI] * y[W_PLANET] + m22 * y[W_PLANET] ** 2)
    potential = 0.5 * p[K_COUPLING] * (y[THETA] - y[PHI]) ** 2
    delta = p[R_PG] * y[PLANET] - p[ARM] * y[PHI] + p[MESH_OFFSET]
    gap = abs(delta) - 0.5 * p[BACKLASH]
    if gap > 0.0:
        potential += 0.5 * p[MESH_K] * gap * gap
    return kinetic, potential
