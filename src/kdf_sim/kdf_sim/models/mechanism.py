"""Kinematics of the double crank with cycloidal-crank input (paper section 2, Fig. 2).

The planet carrier AB is the crankshaft (angle ``phi``, length ``k = r_cg + r_pg``). The
planet of radius ``r_pg`` rolls outside the fixed center gear of radius ``r_cg`` and turns
relative to the carrier by ``i (phi - beta)``, ``i = r_cg / r_pg``; turning the center gear
by ``beta`` shifts the phase. The crank pin C sits on the planet at the eccentricity ``e``
(along the carrier at ``phi = beta``). The connecting rod CD (length ``l``) drives the
output crank AD (radius ``a``), which is the flywheel, at the angle ``psi``.

With the complex position ``C = k exp(j phi) + e exp(j (phi + chi))``, ``chi = i (phi - beta)``:
``psi = arg C + s arccos((a^2 + |C|^2 - l^2) / (2 a |C|))``, ``s = +1 or -1`` the assembly
branch. ``psi'`` and ``psi''`` (derivatives by ``phi``) are analytic. All lengths in m,
angles in rad."""
import math
from dataclasses import dataclass

import numpy as np

from kdf_sim.common.validation import InputError, in_range, shown

# Physical ranges of the design parameters (m, kg, kg m^2): from a model's to a ship engine's.
LENGTH = (1e-4, 10.0)  # m: r_cg, r_pg, crank_radius, rod_length
FLYWHEEL = (1e-6, 1e4)  # kg m^2
MASS = (0.0, 1e4)  # kg or kg m^2: the other masses and inertias
LENGTHS = ('r_cg', 'r_pg', 'crank_radius', 'rod_length')
MASS_UNITS = {'flywheel': 'kg m^2', 'planet_mass': 'kg', 'planet_inertia': 'kg m^2',
              'pin_mass': 'kg', 'rod_mass': 'kg', 'rod_inertia': 'kg m^2',
              'counterweight_inertia': 'kg m^2'}


def parameter_range(name: str) -> tuple[float, float, str]:
    """(low, high, unit) of a design parameter by name (a length, a mass, an inertia,
    ``rod_centre``); KeyError for another name."""
    if name in LENGTHS:
        return (*LENGTH, 'm')
    if name == 'rod_centre':
        return 0.0, 1.0, ''
    return (*(FLYWHEEL if name == 'flywheel' else MASS), MASS_UNITS[name])

# Least distance of the transmission angle from a toggle position (|cos| = 1) that is
# accepted: at a toggle psi' is infinite and the mechanism jams.
TOGGLE_MARGIN = 1e-6


@dataclass(frozen=True)
class Geometry:
    """Dimensions of the mechanism (m): center gear and planet radii, output crank radius
    ``a`` (the flywheel's pin circle), rod length ``l``; ``branch`` +1 or -1."""
    r_cg: float
    r_pg: float
    crank_radius: float
    rod_length: float
    branch: int = 1

    def __post_init__(self):
        for name in LENGTHS:  # kept as floats: a value may come as text from a file
            object.__setattr__(self, name, in_range(f'mechanism.{name}', getattr(self, name),
                                                    *LENGTH, 'm'))
        if isinstance(self.branch, bool) or not isinstance(self.branch, (int, float)) \
                or self.branch not in (1, -1):
            raise InputError('mechanism.branch', f'must be +1 or -1, got {shown(self.branch)}')
        object.__setattr__(self, 'branch', int(self.branch))

    @property
    def ratio(self) -> float:
        """i = r_cg / r_pg: the main order of the non-uniformity."""
        return self.r_cg / self.r_pg

    @property
    def carrier(self) -> float:
        """k = r_cg + r_pg: length of the planet carrier AB (m)."""
        return self.r_cg + self.r_pg


@dataclass
class Kinematics:
    """Positions (complex, m) and first and second derivatives by ``phi`` at each angle.
    Velocities are the derivatives times ``phidot``."""
    phi: np.ndarray
    psi: np.ndarray
    dpsi: np.ndarray
    ddpsi: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    db: np.ndarray
    dc: np.ndarray
    dd: np.ndarray
    ddb: np.ndarray
    ddc: np.ndarray
    ddd: np.ndarray
    rod_angle: np.ndarray
    drod_angle: np.ndarray
    ddrod_angle: np.ndarray


def kinematics(geometry: Geometry, eccentricity: float, phase: float,
               phi: np.ndarray) -> Kinematics:
    """Kinematics at the crank angles ``phi`` (rad, array) for eccentricity ``e`` (m) and
    phase ``beta`` (rad). InputError if the mechanism cannot assemble at some angle."""
    g = geometry
    e = in_range('eccentricity', eccentricity, 0.0, g.r_pg, 'm')
    beta = in_range('phase', phase)
    phi = np.asarray(phi, dtype=float)
    i, k, a, rod = g.ratio, g.carrier, g.crank_radius, g.rod_length
    carrier = np.exp(1j * phi)
    pin = e * np.exp(1j * (phi + i * (phi - beta)))
    b = k * carrier
    c = b + pin
    db, ddb = 1j * b, -b
    dc = db + 1j * (1 + i) * pin
    ddc = ddb - (1 + i) ** 2 * pin
    # Derivatives of log C = log rho + j gamma.
    z = dc / c
    dz = ddc / c - z ** 2
    rho = np.abs(c)
    # arg C = phi + arg(k + e exp(j chi)); the second term stays within (-pi/2, pi/2) as
    # e < k, so psi is continuous in phi and psi - phi periodic, with no unwrapping.
    gamma = phi + np.angle(k + e * np.exp(1j * i * (phi - beta)))
    drho = rho * z.real
    ddrho = drho * z.real + rho * dz.real
    dgamma, ddgamma = z.imag, dz.imag
    # Angle at A between AC and AD: arccos of u(rho).
    u = (a * a + rho * rho - rod * rod) / (2 * a * rho)
    if np.any(np.abs(u) > 1 - TOGGLE_MARGIN):
        raise InputError('mechanism', _assembly_message(g, e, rho))
    du = 1 / (2 * a) - (a * a - rod * rod) / (2 * a * rho ** 2)
    ddu = (a * a - rod * rod) / (a * rho ** 3)
    root = np.sqrt(1 - u * u)
    dacos, ddacos = -1 / root, -u / root ** 3
    s = g.branch
    angle = np.arccos(u)
    dangle = dacos * du * drho
    ddangle = ddacos * (du * drho) ** 2 + dacos * (ddu * drho ** 2 + du * ddrho)
    psi = gamma + s * angle
    dpsi = dgamma + s * dangle
    ddpsi = ddgamma + s * ddangle
    d = a * np.exp(1j * psi)
    dd = 1j * dpsi * d
    ddd = (1j * ddpsi - dpsi ** 2) * d
    cd = d - c
    w = (dd - dc) / cd
    dw = (ddd - ddc) / cd - w ** 2
    return Kinematics(phi=phi, psi=psi, dpsi=dpsi, ddpsi=ddpsi, b=b, c=c, d=d, db=db, dc=dc, dd=dd,
                      ddb=ddb, ddc=ddc, ddd=ddd, rod_angle=np.angle(cd), drod_angle=w.imag,
                      ddrod_angle=dw.imag)


def check_assembly(geometry: Geometry, eccentricity_max: float) -> None:
    """InputError unless the mechanism assembles (away from a toggle) at every angle for every
    eccentricity up to ``eccentricity_max``: then |C| sweeps [k - e_max, k + e_max]
    (e_max <= r_pg < k, so C never reaches A)."""
    g = geometry
    k, a, rod = g.carrier, g.crank_radius, g.rod_length
    rho = np.array([k - eccentricity_max, k + eccentricity_max])
    # u(rho) is increasing for a < l, else convex with its minimum at sqrt(a^2 - l^2):
    # the ends and that point bound it.
    if a > rod and rho[0] <= math.sqrt(a * a - rod * rod) <= rho[-1]:
        rho = np.append(rho, math.sqrt(a * a - rod * rod))
    u = (a * a + rho * rho - rod * rod) / (2 * a * rho)
    if np.any(np.abs(u) > 1 - TOGGLE_MARGIN):
        raise InputError('mechanism', _assembly_message(g, eccentricity_max, rho))


def _assembly_message(g, e, rho):
    return (f'cannot assemble: the rod (rod_length {g.rod_length:g} m) and the output crank '
            f'(crank_radius {g.crank_radius:g} m) reach distances from A in '
            f'[{abs(g.crank_radius - g.rod_length):g}, {g.crank_radius + g.rod_length:g}] m, '
            f'but the crank pin C (carrier r_cg + r_pg = {g.carrier:g} m, eccentricity {e:g} m) '
            f'moves over [{rho.min():g}, {rho.max():g}] m')


@dataclass(frozen=True)
class Masses:
    """Inertia properties of the moving parts (kg, kg m^2, m): the flywheel's inertia about
    A; the planet (mass, inertia about its centre B); the block with the crank pin at C;
    the rod (mass, inertia about its centre of mass, which lies ``rod_centre`` of the way
    from C to D); the counterweight on the carrier (inertia about A). Planet and
    counterweight turn at constant speed ratios, so they add constant inertia; the pin
    block, the rod and above all the flywheel make the inertia depend on ``phi``."""
    flywheel: float
    planet_mass: float = 0.0
    planet_inertia: float = 0.0
    pin_mass: float = 0.0
    rod_mass: float = 0.0
    rod_inertia: float = 0.0
    rod_centre: float = 0.5
    counterweight_inertia: float = 0.0

    def __post_init__(self):
        for name in (*MASS_UNITS, 'rod_centre'):  # kept as floats, as Geometry's
            object.__setattr__(self, name, in_range(f'masses.{name}', getattr(self, name),
                                                    *parameter_range(name)))


@dataclass
class Dynamics:
    """Reduced inertia of the mechanism at the crankshaft ``J(phi)`` (kg m^2) and
    ``J'(phi)`` (kg m^2/rad), with the kinematics it was computed from."""
    kinematics: Kinematics
    inertia: np.ndarray
    dinertia: np.ndarray

    def drive_torque(self, speed: float | np.ndarray,
                     acceleration: float | np.ndarray = 0.0) -> np.ndarray:
        """Torque the crankshaft must apply to drive the mechanism (N m): the Lagrange
        equation of the one-degree-of-freedom mechanism, ``J phiddot + J' phidot^2 / 2``.
        At uniform speed this is the paper's compensation torque (eq. 2 with all bodies)."""
        return self.inertia * acceleration + 0.5 * self.dinertia * speed ** 2


def dynamics(geometry: Geometry, masses: Masses, eccentricity: float, phase: float,
             phi: np.ndarray) -> Dynamics:
    """Reduced inertia ``J = J_const + I psi'^2 + m_pin |C'|^2 + m_rod |G'|^2 + I_rod theta'^2``
    and its derivative, at the crank angles ``phi``."""
    k = kinematics(geometry, eccentricity, phase, phi)
    m = masses
    ratio = geometry.ratio
    constant = (m.planet_mass * geometry.carrier ** 2 + m.planet_inertia * (1 + ratio) ** 2
                + m.counterweight_inertia)
    dg = k.dc + m.rod_centre * (k.dd - k.dc)
    ddg = k.ddc + m.rod_centre * (k.ddd - k.ddc)
    inertia = (constant + m.flywheel * k.dpsi ** 2 + m.pin_mass * np.abs(k.dc) ** 2
               + m.rod_mass * np.abs(dg) ** 2 + m.rod_inertia * k.drod_angle ** 2)
    dinertia = 2 * (m.flywheel * k.dpsi * k.ddpsi + m.pin_mass * np.real(np.conj(k.dc) * k.ddc)
                    + m.rod_mass * np.real(np.conj(dg) * ddg)
                    + m.rod_inertia * k.drod_angle * k.ddrod_angle)
    return Dynamics(kinematics=k, inertia=inertia, dinertia=dinertia)


def rod_force(kin: Kinematics, flywheel_inertia: float, speed: float | np.ndarray,
              acceleration: float | np.ndarray = 0.0) -> np.ndarray:
    """Axial force in the rod (N, tension positive) that accelerates the flywheel, the rod
    taken as a two-force member: the power the rod delivers at D, ``-F (u . D') phidot``
    with ``u`` the unit vector from C to D, equals ``I psidot psiddot``."""
    u = (kin.d - kin.c) / np.abs(kin.d - kin.c)
    psi_ddot = kin.ddpsi * speed ** 2 + kin.dpsi * acceleration
    along = np.real(np.conj(u) * kin.dd)
    return -flywheel_inertia * psi_ddot * kin.dpsi / along
