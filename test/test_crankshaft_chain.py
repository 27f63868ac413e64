"""The crankshaft as a chain of inertias: its data's checks, its modes against closed forms and
the published facts of Mendes et al. (2008), the drivetrain on it, and ``kdf sweep --device
none``."""
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from harness import run_kdf
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.dynamics.assembly import GRID
from kdf_sim.dynamics.drivetrain import Driveline, build_crankshaft_chain, build_drivetrain
from kdf_sim.dynamics.modes import linear_modes
from kdf_sim.dynamics.sweep import chain_sweep
from kdf_sim.models.crankshaft import MENDES_CRANKSHAFT, Crankshaft
from kdf_sim.models.engines import builtin_engine

ENGINE = builtin_engine('mendes2008_6cyl')
# The published first mode (Mendes et al. 2008, the data's README) and the speed where the
# 6th order (the main order's double, the strongest below the 7th) meets it.
FIRST_MODE_HZ = 216.6
SIXTH_ORDER_RPM = FIRST_MODE_HZ * 60 / 6


def oscillating_mean():
    """Mean of m x'^2 over a revolution: the oscillating masses' mean inertia (kg m^2)."""
    c = ENGINE.cylinder
    _, du, _ = c.stroke(np.linspace(0.0, 2 * math.pi, GRID, endpoint=False))
    return float(np.mean(c.oscillating_mass * du * du))


def test_two_inertias_on_a_shaft_follow_the_closed_form():
    j1, j2, k = 0.3, 2.0, 4.0e5
    shaft = Crankshaft(names=('crank', 'flywheel'), inertias=(j1, j2), stiffnesses=(k,),
                       throws=(0,) * 6)
    expected = math.sqrt(k * (j1 + j2) / (j1 * j2))
    assert shaft.natural_frequencies() == pytest.approx([expected], rel=1e-12)
    # The model of it with the six cylinders on the crank: its given inertia is the total
    # mean, so the linear mode is the same.
    frequencies, shapes = linear_modes(build_crankshaft_chain(ENGINE, shaft, 1500 * RPM))
    assert frequencies * 2 * math.pi == pytest.approx([expected], rel=1e-9)
    # The flywheel moves against the crank in the ratio of the inertias.
    assert shapes[1, 0] / shapes[0, 0] == pytest.approx(-j1 / j2, rel=1e-9)


def test_mendes_first_mode_as_published_with_the_mean_inertias():
    model = build_crankshaft_chain(ENGINE, MENDES_CRANKSHAFT, 1500 * RPM)
    frequencies, _ = linear_modes(model)
    assert frequencies[0] == pytest.approx(FIRST_MODE_HZ, abs=0.5)
    # The throws' constant inertias are the given ones less the masses' mean inertia.
    throws = list(MENDES_CRANKSHAFT.throws)
    given = np.array(MENDES_CRANKSHAFT.inertias)
    assert model.inertia[throws] == pytest.approx(given[throws] - oscillating_mean(), rel=1e-12)
    # The other convention adds it: every throw heavier, the first mode lower.
    added = build_crankshaft_chain(ENGINE, replace(MENDES_CRANKSHAFT,
                                                   inertias_include_masses=False), 1500 * RPM)
    assert added.inertia[throws] == pytest.approx(given[throws], rel=1e-12)
    assert linear_modes(added)[0][0] < FIRST_MODE_HZ - 5


def test_rotating_masses_add_to_the_throws_only_in_the_other_convention():
    engine = builtin_engine('mendes2008_6cyl')
    engine.rotating_mass = 1.5  # kg at the crank radius
    r = engine.cylinder.crank_radius
    throws = list(MENDES_CRANKSHAFT.throws)
    given = np.array(MENDES_CRANKSHAFT.inertias)[throws]
    included = build_crankshaft_chain(engine, MENDES_CRANKSHAFT, 1500 * RPM)
    assert included.inertia[throws] == pytest.approx(given - oscillating_mean(), rel=1e-12)
    added = build_crankshaft_chain(
        engine, replace(MENDES_CRANKSHAFT, inertias_include_masses=False), 1500 * RPM)
    assert added.inertia[throws] == pytest.approx(given + 1.5 * r * r, rel=1e-12)


@pytest.mark.parametrize('change, field, words', [
    ({'stiffnesses': (1e6,) * 4 + (-1e6,) + (1e6,) * 3}, 'crankshaft.stiffness[4]', 'N m/rad'),
    ({'throws': (2, 3, 9, 5, 6, 7)}, 'crankshaft.throws[2]', '[0, 8] node index'),
    ({'inertias': (0.017,) * 8}, 'crankshaft.inertia', '9 to 9 entries'),
    ({'names': ('a',) * 9}, 'crankshaft.names[1]', 'named twice'),
    ({'shaft_damping': (1.0,) * 8}, 'crankshaft.loss_factor', 'given once'),
    ({'node_damping': (-1.0,) * 9}, 'crankshaft.node_damping[0]', 'N m s/rad'),
])
def test_bad_crankshaft_data_name_the_field(change, field, words):
    with pytest.raises(InputError) as error:
        replace(MENDES_CRANKSHAFT, **change)
    assert error.value.field == field and words in error.value.message


def test_the_chain_checks_the_throws_against_the_engine():
    five = replace(MENDES_CRANKSHAFT, throws=(2, 3, 4, 5, 6))
    with pytest.raises(InputError, match='crankshaft.throws: 5 throws for the 6 cylinders'):
        build_crankshaft_chain(ENGINE, five, 1500 * RPM)
    light = replace(MENDES_CRANKSHAFT, inertias=(0.017, 0.009, 0.004) + (0.0467,) * 5 + (2.0,))
    with pytest.raises(InputError) as error:
        build_crankshaft_chain(ENGINE, light, 1500 * RPM)
    assert error.value.field == 'crankshaft.inertia[2]' and 'kg m^2' in error.value.message


def test_drivetrain_on_a_chain_puts_the_device_on_its_flywheel_end():
    d = Driveline()
    model = build_drivetrain(ENGINE, 'smf', crankshaft=MENDES_CRANKSHAFT)
    crank = model.index('crankshaft')
    assert model.names[:crank] == MENDES_CRANKSHAFT.names[:-1]
    assert model.inertia[crank] == pytest.approx(MENDES_CRANKSHAFT.inertias[-1] + d.smf_flywheel)
    assert model.springs[model.spring_into(model.index('gearbox_input'))].upstream == crank
    # The cylinders on the throws: six variable inertias, one a throw.
    assert sorted(model.vi_node.tolist()) == list(MENDES_CRANKSHAFT.throws)
    # A loss factor as viscous damping at the chain's first mode: eta k / omega_1.
    omega = MENDES_CRANKSHAFT.natural_frequencies()[0]
    assert model.springs[0].damping == pytest.approx(0.035 * 1.106e6 / omega, rel=1e-12)
    # The chain's mode in the drivetrain, the device's inertia on its flywheel end.
    frequencies, _ = linear_modes(model)
    assert any(abs(f - 216) < 5 for f in frequencies)
    with pytest.raises(InputError, match='crankshaft.names.1.'):
        build_drivetrain(ENGINE, 'smf', crankshaft=replace(
            MENDES_CRANKSHAFT, names=('pulley', 'gearbox_input') + MENDES_CRANKSHAFT.names[2:]))


@pytest.fixture(scope='module')
def published():
    # The article's speed grid (25 rpm), refined around the peaks.
    speeds = [float(n) for n in np.arange(1000.0, 2575.0, 25.0)]
    return chain_sweep(ENGINE, MENDES_CRANKSHAFT, speeds, 1.0)


def test_the_6th_order_resonance_is_found_within_10_rpm(published):
    assert published['eigenfrequencies_hz'][0] == pytest.approx(FIRST_MODE_HZ, abs=0.5)
    shaft = published['shafts'][-1]
    assert shaft['name'] == 'cyl6-flywheel'
    assert published['peak_speed_rpm'] == pytest.approx(SIXTH_ORDER_RPM, abs=10)
    # Refined: the peak's neighbours within 5 rpm, not the grid's 25.
    speeds = np.array(shaft['speed_rpm'])
    nearest = np.sort(np.abs(speeds - published['peak_speed_rpm']))[:2]
    assert np.all(nearest <= 5.0) and published['converged']
    # At resonance the sum of the order amplitudes exceeds half the peak-to-peak torque (the
    # orders do not all peak at once).
    i = int(np.argmax(shaft['vibratory_torque_nm']))
    assert shaft['vibratory_torque_nm'][i] > shaft['half_peak_to_peak_nm'][i]


def test_kdf_sweep_device_none_reports_both_torques(tmp_path):
    plot, campbell = tmp_path / 'chain.png', tmp_path / 'campbell.png'
    result = run_kdf(['sweep', '--engine', 'mendes2008_6cyl', '--device', 'none', '--json',
                      '--no-progress', '--speed-rpm', '2000', '2300', '7', '--plot', str(plot),
                      '--campbell', str(campbell)])
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out['method'] == 'harmonic' and out['damping'] == 'loss-factor-per-harmonic'
    assert out['inertias'] == 'mean-included'
    assert out['peak_speed_rpm'] == pytest.approx(SIXTH_ORDER_RPM, abs=10)
    for shaft in out['shafts']:
        assert len(shaft['speed_rpm']) == len(shaft['vibratory_torque_nm']) \
            == len(shaft['half_peak_to_peak_nm']) > 7
    assert plot.stat().st_size > 10000 and campbell.stat().st_size > 10000
    bad = run_kdf(['sweep', '--engine', 'mendes2008_6cyl', '--device', 'none', '--steady',
                   'time', '--plot', str(plot), '--campbell', str(campbell)])
    assert bad.returncode == 2 and 'frozen' in bad.stderr
    bad = run_kdf(['sweep', '--steady', 'time'])
    assert bad.returncode == 2 and '--steady' in bad.stderr
