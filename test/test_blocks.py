"""Blocks of samples without ROS: the sim's chunks and blocks (which samples go where), the
pacing of chunks, the samples of a block as order tracking takes them, and the channels the
compiled model reports, against the one-sample-at-a-time stepping and the mechanism's own
kinematics."""
import math

import numpy as np
import pytest

from kdf_analysis.bags.blocks import BlockSamples, block_stamps_ns, signal_arrays
from kdf_analysis.orders.joints import JointPick, JointSamples, Outcome
from kdf_sim.common.units import CYCLE, REVOLUTION
from kdf_sim.common.validation import InputError
from kdf_sim.models.mechanism import kinematics, rod_force
from kdf_sim.runtime.blocks import BlockAssembler, Schedule, block_size, last_sample
from kdf_sim.runtime.control_rate import every_nth
from kdf_sim.runtime.pacing import Pacer
from kdf_sim.runtime.parameters import PARAMETERS, build_simulation, resolved


@pytest.mark.parametrize('control_every, sample_every, last', [(10, 10, 95), (1, 1, 7),
                                                              (10, 3, None), (4, 10, 41)])
def test_chunks_cover_every_sample_once_and_end_on_the_operating_point(control_every,
                                                                       sample_every, last):
    schedule = Schedule(control_every, sample_every, last)
    done, made, per_sample = 0, [0], [0]  # sample 0, the initial state, goes out at the start
    while (count := schedule.chunk(done)) and done < 200:
        end = done + count
        assert schedule.with_control(end) or end == last
        assert count <= control_every
        per_sample += [done + 1 + i for i in schedule.per_sample(done + 1, count)]
        made += list(range(done + 1, end + 1))
        done = end
    top = last if last is not None else done
    assert made == list(range(top + 1))
    assert per_sample == list(range(0, top + 1, sample_every))
    assert schedule.chunk(top) == (0 if last is not None else control_every)


def test_blocks_are_the_samples_in_order_whatever_the_chunks():
    rng = np.random.default_rng(3)
    samples = rng.normal(size=(3, 1000))
    assembler, blocks, first = BlockAssembler(3, 64), [], 0
    while first < 1000:
        count = min(int(rng.integers(1, 150)), 1000 - first)
        blocks += assembler.add(samples[:, first:first + count], first)
        first += count
    assert all(block.shape == (3, 64) for _, block in blocks)
    rest = assembler.flush()
    assert rest[1].shape == (3, 1000 % 64) and assembler.flush() is None
    blocks.append(rest)
    assert [index for index, _ in blocks] == list(range(0, 1000, 64))
    assert np.array_equal(np.concatenate([b for _, b in blocks], axis=1), samples)
    # Channel after channel, as the message holds them.
    assert np.array_equal(blocks[0][1].ravel()[64:128], samples[1, :64])
    with pytest.raises(ValueError, match='sample 1001 follows 999'):
        assembler.add(samples[:, :1], 1001)


def test_block_sizes_rates_and_the_last_sample():
    assert block_size(10000.0, 100.0) == 100 and block_size(1000.0, 300.0) == 3
    assert block_size(50.0, 100.0) == 1
    assert every_nth(10000.0, 1000.0, 'joint_states_rate') == 10
    assert every_nth(10000.0, 0.0, 'joint_states_rate') == 1
    with pytest.raises(InputError, match='joint_states_rate: must divide publish_rate 10000'):
        every_nth(10000.0, 3000.0, 'joint_states_rate')
    for duration, period_ns, last in ((0.2, 100_000, 2000), (1.0, 1_000_000, 1000),
                                      (1e-9, 100_000, 1), (0.00015, 100_000, 2)):
        assert last_sample(duration, period_ns) == last
        assert last * period_ns >= duration * 1e9 > (last - 1) * period_ns


@pytest.mark.parametrize('factor', [1.0, 0.5, 3.0])
def test_paced_chunks_go_out_when_their_last_sample_is_due_and_never_before(factor):
    # 10 samples of 0.1 ms a chunk: the pacer counts chunks of 1 ms of sim time.
    period, every = 1e-4, 10
    pacer, chunks = Pacer(period * every, factor, now=0.0), 0
    for now in np.arange(0.0, 0.05, 0.00037):
        chunks += pacer.due(float(now), chunks)
        last_sample_time = chunks * every * period
        assert last_sample_time <= now * factor + 1e-12  # nothing ahead of its time
        assert last_sample_time > now * factor - every * period  # nor a chunk behind
    assert pacer.timer_period == pytest.approx(every * period / factor)


def test_block_stamps_are_the_per_sample_stamps():
    for period_ns in (100_000, 333_333, 20_833, 50_000):
        index = np.arange(0, 2_000_000, 997, dtype=np.int64)
        stamps = block_stamps_ns(0, period_ns * 1e-9, 2_000_000)[index]
        assert np.array_equal(stamps, index * period_ns)
    assert block_stamps_ns(5_000_000_000, 1e-4, 3).tolist() == [5_000_000_000, 5_000_100_000,
                                                                 5_000_200_000]


def test_the_samples_of_a_block_as_the_tracker_takes_them():
    channels = ['crankshaft/position', 'crankshaft/velocity', 'flywheel/position', 'rod_force']
    data = np.arange(20, dtype=float).reshape(4, 5)
    data[1, 2] = math.nan
    pick = BlockSamples(JointPick('crankshaft', 'velocity', 'flywheel'))
    value, angle = pick.picked(channels, 5, data.ravel())
    assert np.array_equal(value, data[1], equal_nan=True) and np.array_equal(angle, data[2])
    samples = JointSamples(pick.pick)
    outcomes = [samples.take(s, 1, 1000 * k)[0] for k, s in enumerate(pick.samples(value, angle))]
    assert outcomes == [Outcome.TRACKED] * 2 + [Outcome.INVALID] + [Outcome.TRACKED] * 2
    # The angle from a velocity (integrated), the joint's own position.
    speed = BlockSamples(JointPick('crankshaft', 'position', angle_from_speed=True))
    assert speed.channels == ('crankshaft/position', 'crankshaft/velocity')
    # Without the channels, or with samples that are not channels x count: nothing.
    assert pick.picked(channels[:2], 5, data[:2].ravel()) is None
    assert pick.picked(channels, 5, data.ravel()[:-1]) is None


def test_positions_that_wrap_are_unwrapped_from_the_cycle_start():
    t = np.arange(0.0, 1.0, 1e-3)
    angle = 5.0 + 300.0 * t
    x = np.cos(angle)
    for wrap in (REVOLUTION, CYCLE):
        t2, a2, x2 = signal_arrays(t[::-1], np.mod(angle, wrap)[::-1], x[::-1], False, 'bag')
        assert np.array_equal(t2, t) and np.array_equal(x2, x)
        assert a2 == pytest.approx(angle, abs=1e-9)
    with pytest.raises(InputError, match='--joint: bag has 1 samples'):
        signal_arrays(t[:2], np.array([1.0, math.nan]), x[:2], False, 'bag')


@pytest.fixture(scope='module')
def kdf_simulation():
    values = resolved({s.name: s.default for s in PARAMETERS})
    return values, build_simulation(values)


def test_a_block_of_samples_is_the_samples_one_at_a_time(kdf_simulation):
    values, _ = kdf_simulation
    one, block = build_simulation(values), build_simulation(values)
    period = 1e-4
    singles = np.concatenate([one.advance(period) for _ in range(40)], axis=1)
    blocks = np.concatenate([block.advance(period, 10) for _ in range(4)], axis=1)
    assert np.array_equal(singles, blocks) and np.array_equal(one.model.y, block.model.y)
    assert one.time == block.time and one.model.time == block.model.time
    s = block.sample(blocks[:, -1])
    again = block.sample()  # computed from the state: the same
    assert s == again and s.speed == blocks[3, -1] and s.rod_force == blocks[-1, -1]
    assert [name for name, _ in block.channels] == [
        f'{j}/{f}' for f in ('position', 'velocity', 'effort')
        for j in ('crankshaft', 'flywheel', 'gearbox_input')] + ['load_torque', 'rod_force']


def test_the_kdf_channels_are_the_mechanism_kinematics(kdf_simulation):
    values, _ = kdf_simulation
    sim = build_simulation(values)
    design = sim.model.kdf.design
    e, beta = design.eccentricity_max, 0.4  # e on a table of the blend: no blending error
    for actuator, value in ((sim.eccentricity, e), (sim.phase, beta)):
        actuator.position = actuator.command = value
    channels = sim.advance(1e-4, 300)
    phi, psi, w, psi_dot = channels[0], channels[1], channels[3], channels[4]
    k = kinematics(design.geometry, e, beta, phi)
    # Tables of 1024 points over chi, linearly interpolated: (2 pi / 1024)^2 / 8 |d2 psi/dchi2|
    # (measured 3e-7 rad; with the phase left out, 0.036 rad).
    assert np.max(np.abs((psi - phi) - (k.psi - k.phi))) < 2e-6
    assert psi_dot == pytest.approx(k.dpsi * w, rel=1e-5)
    acceleration = sim.model.accelerations()[sim.crank]
    assert channels[-1, -1] == pytest.approx(rod_force(
        kinematics(design.geometry, e, beta, phi[-1:]), design.masses.flywheel, w[-1],
        acceleration)[0], rel=1e-4)


def test_without_a_kdf_the_flywheel_is_the_crankshaft_and_the_engine_torque_its_table():
    values = resolved({**{s.name: s.default for s in PARAMETERS}, 'engine': 'harmonic',
                       'device': 'smf'})
    sim = build_simulation(values)
    channels = sim.advance(1e-4, 200)
    assert np.array_equal(channels[0], channels[1]) and np.array_equal(channels[3], channels[4])
    assert np.isnan(channels[7]).all() and np.isnan(channels[-1]).all()
    # The harmonic engine: mean plus its orders at full load, no oscillating masses.
    phi = channels[0]
    torque = 170.0 + 350.0 * np.cos(1.5 * phi) + 90.0 * np.cos(3.0 * phi)
    assert np.max(np.abs(channels[6] - torque)) < 0.01  # a table of 2880 points over 4 pi
