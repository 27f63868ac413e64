"""The Vold-Kalman order filter against closed forms: exact envelopes where the truth has no
p-th derivative, the -3 dB bandwidth and zero phase of its response, the step response of the
continuous filter, the scatter in white noise, the joint separation of close orders, uneven
stamps, invisible block seams, the streaming variant's latency; outputs and bad input."""
import math

import numpy as np
import pytest

from kdf_analysis.orders import accuracy
from kdf_analysis.orders.vold_kalman import (
    StreamingVoldKalman,
    vold_kalman,
    write_vold_kalman,
)
from kdf_analysis.orders.vold_kalman_response import (
    SEAM,
    decay_rate,
    envelope_noise_sd,
    response,
    settle_time,
)
from kdf_analysis.orders.vold_kalman_solver import Envelopes
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError


def run_up(rate=2000.0, duration=10.0, start_rpm=600.0, stop_rpm=4000.0):
    t = np.arange(0.0, duration, 1.0 / rate)
    w0, w1 = start_rpm * RPM, stop_rpm * RPM
    return t, 0.123 + w0 * t + 0.5 * (w1 - w0) / duration * t ** 2


def signal(envelopes, orders, angle, mean=0.0):
    return mean + np.real(np.asarray(envelopes) * np.exp(1j * np.outer(orders, angle))).sum(0)


def streamed(stream, t, angle, value, chunk):
    parts = [stream.advance(t[i:i + chunk], angle[i:i + chunk], value[i:i + chunk])
             for i in range(0, t.size, chunk)]
    return Envelopes.join([*parts, stream.finish()], stream.orders.size)


def test_constant_orders_on_a_run_up_are_exact_to_the_ends():
    # A constant envelope and mean have no second derivative: the truth costs nothing, so it
    # is the minimiser, the ends included.
    t, angle = run_up()
    orders, c = [1.5, 3.0, 4.5], np.array([2.0 * np.exp(0.4j), 0.7 * np.exp(-2j), 0.2j])
    result = vold_kalman(t, angle, signal(c[:, None], orders, angle, 5.0), orders, 1.0)
    assert np.abs(result.envelopes - c[:, None]).max() < 1e-9
    assert result.residual == pytest.approx(np.full(t.size, 5.0), abs=1e-9)
    assert result.speed == pytest.approx(np.gradient(angle, t), rel=1e-12)


def test_noise_scatter_is_the_predicted_one_on_the_accuracy_run_up():
    record = accuracy.run_up(np.random.default_rng(5), 20.0)  # 10 kHz, noise 0.2
    bandwidth = 2.0
    result = vold_kalman(record.time, record.angle, record.value, record.orders, bandwidth)
    inner = (record.time > 2.0) & (record.time < 18.0)
    true = record.truth(record.angle[:1])
    error = (result.envelopes[:, inner] - true) * np.exp(-1j * np.angle(true))
    sd = envelope_noise_sd(record.noise_sd, 1.0 / accuracy.SAMPLE_RATE, bandwidth)
    for part in (error.real, error.imag):  # amplitude; amplitude times phase
        assert np.std(part, axis=1) == pytest.approx(np.full(3, sd), rel=0.2)
        assert np.abs(part).max() < 4.4 * sd


@pytest.mark.parametrize('filter_order', [1, 2, 3])
def test_bandwidth_is_the_minus_3_db_point_without_phase(filter_order):
    # An order modulated at f_m in amplitude: its envelope keeps H(f_m) of the modulation, in
    # phase; H(B) = 1 / sqrt 2 and H(2 B) = 1 / (1 + 16 (sqrt 2 - 1)).
    t, angle = run_up(duration=12.0)
    bandwidth = 1.0
    inner = (t > 4.0) & (t < 8.0)
    for modulation in (bandwidth, 2.0 * bandwidth):
        envelope = 2.0 * (1.0 + 0.3 * np.cos(2 * math.pi * modulation * t)) * np.exp(0.5j)
        stream = StreamingVoldKalman([3.0], bandwidth, filter_order=filter_order)
        out = streamed(stream, t, angle, signal(envelope[None, :], [3.0], angle), 4000)
        kept = np.abs(out.envelopes[0]) / 2.0 - 1.0
        fit = np.linalg.lstsq(np.column_stack([np.cos(2 * math.pi * modulation * t[inner]),
                                               np.sin(2 * math.pi * modulation * t[inner])]),
                              kept[inner], rcond=None)[0]
        expected = response(modulation, bandwidth, filter_order)
        assert math.hypot(*fit) / 0.3 == pytest.approx(expected, rel=2e-4)
        assert abs(fit[1]) < 1e-4  # no phase lag of the modulation
    assert response(bandwidth, bandwidth, filter_order) == pytest.approx(1 / math.sqrt(2))


def test_an_amplitude_step_settles_as_the_bandwidth_predicts():
    # For H = 1 / (1 + (f / f_c)^4) the step response is 1 - exp(-s t) cos(s t) / 2 after the
    # step and exp(s t) cos(s t) / 2 before it, s = decay_rate(B) = 5.54 B. The real data
    # term adds the step's image from 2 k w away, at most about (s / 2) / (2 k w) of it.
    rate, bandwidth, order, speed = 5000.0, 1.0, 3.0, 3000 * RPM
    t = np.arange(0.0, 12.0, 1.0 / rate)
    angle = speed * t
    step_time = 6.0 + 0.3 / rate  # between two samples
    amplitude = np.where(t < step_time, 1.0, 2.0)
    result = vold_kalman(t, angle, amplitude * np.cos(order * angle + 0.3), [order], bandwidth)
    s = decay_rate(bandwidth)
    assert s == pytest.approx(5.538 * bandwidth, rel=1e-3)
    after = t - step_time
    shape = np.where(after >= 0, 1 - 0.5 * np.exp(-s * after) * np.cos(s * after),
                     0.5 * np.exp(s * after) * np.cos(s * after))
    error = np.abs(result.envelopes[0] - (1.0 + shape) * np.exp(0.3j))
    near = np.abs(after) < 3.0
    assert error[near].max() < 1.5 * (s / 2) / (2 * order * speed)
    # Settled to 1e-3 of the step after settle_time(B, 2, 1e-3) = 1.25 / B, not much before.
    settled = settle_time(bandwidth, 2, 1e-3)
    deviation = np.abs(np.abs(result.envelopes[0]) - 2.0)
    assert deviation[after > settled].max() < 1e-3
    assert deviation[(after > 0.5 * settled) & (after < settled)].max() > 1e-2


def test_close_orders_are_separated_jointly_and_leak_alone():
    # accuracy.close_orders: 2 beside 1.5 and 3.5 beside 3 at 1500 rpm, each 10 x weaker,
    # 12.5 Hz apart. At 5 Hz bandwidth a filter of one order passes H(12.5 Hz) = 6 % of its
    # neighbour; solved jointly, the weak orders are within their noise.
    record = accuracy.close_orders(np.random.default_rng(2))
    bandwidth = 5.0
    true = record.truth(record.angle[:1])[:, 0]
    joint = vold_kalman(record.time, record.angle, record.value, record.orders, bandwidth)
    inner = (record.time > 1.0) & (record.time < 5.0)
    sd = envelope_noise_sd(record.noise_sd, 1.0 / accuracy.SAMPLE_RATE, bandwidth)
    assert np.abs(joint.envelopes[:, inner] - true[:, None]).max() < 5.0 * sd
    alone = vold_kalman(record.time, record.angle, record.value, [2.0], bandwidth)
    leak = response(12.5, bandwidth) * abs(true[0])
    assert np.abs(alone.envelopes[0, inner] - true[1]).max() > 0.5 * leak > 20 * sd


def test_residual_and_removed_orders():
    t, angle = run_up(duration=6.0)
    orders, c = [1.5, 2.5, 3.0], np.array([[1.0 + 1j], [0.5], [-0.3j]])
    noise = np.random.default_rng(1).normal(0.0, 0.1, t.size)
    value = signal(c, orders, angle, 2.0) + noise
    calls = []
    result = vold_kalman(t, angle, value, orders, 2.0, progress=lambda *a: calls.append(a))
    assert calls[-1] == (t.size, t.size)
    waveforms = result.waveforms()
    assert waveforms.shape == (3, t.size)
    assert np.abs(result.residual + waveforms.sum(0) - value).max() < 1e-12
    assert np.array_equal(result.removed([]), value - waveforms.sum(0) + waveforms.sum(0))
    assert result.removed(orders) == pytest.approx(result.residual, abs=1e-12)
    # Order 2.5 taken out: what is left is the signal less the true order, to the noise's
    # share in the envelope.
    kept = result.removed([2.5])
    sd = envelope_noise_sd(0.1, t[1] - t[0], 2.0)
    inner = (t > 1.0) & (t < 5.0)
    assert np.abs(kept - (value - signal(c[1:2], [2.5], angle)))[inner].max() < 5 * sd
    with pytest.raises(InputError) as error:
        result.removed([1.5, 4.0])
    assert error.value.field == 'orders[1]'


def test_uneven_stamps_keep_the_bandwidth_in_hz():
    # Jittered steps (0.3 to 1.7 of the mean) and a rate that changes from 2 to 8 kHz: the
    # samples are weighed by their time, so the modulation at B is kept by 1 / sqrt 2 at
    # either rate, and constant orders are exact.
    rng = np.random.default_rng(4)
    jittered = np.cumsum(rng.uniform(0.3, 1.7, 24000)) / 2000.0
    two_rates = np.concatenate([np.arange(0, 6, 1 / 2000), 6 + np.arange(0, 6, 1 / 8000)])
    for t in (jittered, two_rates):
        angle = 0.2 + 2000 * RPM * t + 30.0 * t ** 2
        constant = vold_kalman(t, angle, np.cos(2.0 * angle) + 0.4 * np.cos(3 * angle),
                               [2.0, 3.0], 1.0)
        assert np.abs(constant.envelopes - [[1.0], [0.4]]).max() < 1e-9
        envelope = 1.0 + 0.3 * np.cos(2 * math.pi * t)
        result = vold_kalman(t, angle, envelope * np.cos(2.0 * angle), [2.0], 1.0)
        for low, high in ((3.0, 5.0), (7.0, 9.0)):
            part = (t > low) & (t < high)
            fit = np.linalg.lstsq(np.column_stack([np.cos(2 * math.pi * t[part]),
                                                   np.sin(2 * math.pi * t[part])]),
                                  np.abs(result.envelopes[0, part]) - 1.0, rcond=None)[0]
            assert math.hypot(*fit) / 0.3 == pytest.approx(1 / math.sqrt(2), rel=2e-3)


def test_block_seams_are_invisible():
    # Blocks of 2 settle times, each given out where settle_time of later data is in and
    # the past carried exactly: against one solve of the whole record, the seams differ by
    # what the data cut off still weigh, about SEAM (1e-9) of the signal's size (about 200).
    t, angle = run_up(duration=20.0)
    orders = [1.5, 2.0, 3.0]
    value = (signal([[100 * np.exp(0.4j)], [20 * np.exp(-1j)], [40 * np.exp(-2j)]], orders,
                    angle, 50.0) + np.random.default_rng(3).normal(0.0, 2.0, t.size))
    bandwidth = 2.0
    assert 20.0 > 5 * 2 * settle_time(bandwidth)  # several blocks
    blocked = vold_kalman(t, angle, value, orders, bandwidth).envelopes
    whole = streamed(StreamingVoldKalman(orders, bandwidth, look_ahead=1e9, hop=1e9), t, angle,
                     value, t.size).envelopes
    assert np.abs(blocked - whole).max() < 200 * SEAM
    short = streamed(StreamingVoldKalman(orders, bandwidth, look_ahead=settle_time(bandwidth),
                                         hop=0.05), t, angle, value, 333).envelopes
    assert np.abs(short - whole).max() < 200 * SEAM


def test_streaming_latency_and_chunking():
    t, angle = run_up(duration=8.0)
    value = (signal([[1.0], [0.5j]], [1.5, 3.0], angle)
             + np.random.default_rng(6).normal(0.0, 0.1, t.size))
    bandwidth, look_ahead, hop = 2.0, 0.25, 0.05
    stream = StreamingVoldKalman([1.5, 3.0], bandwidth, look_ahead=look_ahead, hop=hop)
    assert stream.latency == pytest.approx(0.3)
    outputs, waits = [], []
    for i in range(t.size):  # one sample at a time, as live messages bring them
        for sample_time, sample_angle, envelopes in stream.feed(t[i], angle[i], value[i]):
            waits.append(t[i] - sample_time)
            outputs.append((sample_time, sample_angle, envelopes))
    outputs += stream.flush()
    assert [o[0] for o in outputs] == t.tolist()
    # After the first 1 / B (a start holds its output), every sample waits look_ahead to
    # look_ahead + hop.
    steady = np.array(waits)[int(1.5 / bandwidth * 2000):]
    assert steady.min() >= look_ahead and steady.max() <= look_ahead + hop + 1e-3
    chunked = streamed(StreamingVoldKalman([1.5, 3.0], bandwidth, look_ahead, hop), t, angle,
                       value, 777)
    assert np.array_equal(chunked.envelopes, np.array([o[2] for o in outputs]).T)
    # Against the offline filter: the data beyond look_ahead weigh exp(-5.54 B look_ahead).
    offline = vold_kalman(t, angle, value, [1.5, 3.0], bandwidth).envelopes
    difference = np.abs(chunked.envelopes - offline)[:, :-int(look_ahead * 2000)]
    assert difference.max() < 0.1 * math.exp(-decay_rate(bandwidth) * look_ahead)


def test_streaming_skips_bad_samples_and_restarts_on_time_going_back():
    t, angle = run_up(duration=3.0)
    value = np.cos(1.5 * angle)
    stream = StreamingVoldKalman([1.5], 2.0)
    value_bad = value.copy()
    value_bad[100] = np.nan
    first = streamed(stream, t, angle, value_bad, 1000)
    assert first.time.size == t.size - 1 and 100 not in first.time / (t[1] - t[0])
    again = stream.advance(t, angle, value)  # a bag that loops: the same times again
    out = Envelopes.join([again, stream.finish()], 1)
    assert out.time.size == t.size
    assert np.abs(out.envelopes - 1.0).max() < 1e-9


def test_outputs_are_written_whole(tmp_path):
    t, angle = run_up(duration=3.0)
    value = signal([[1.0], [0.5j]], [1.5, 3.0], angle, 1.0)
    result = vold_kalman(t, angle, value, [1.5, 3.0], 2.0)
    paths = write_vold_kalman(result, tmp_path / 'out', remove=[3.0])
    assert paths == [str(tmp_path / 'out' / 'order_waveforms.npz'),
                     str(tmp_path / 'out' / 'order_waveforms.csv')]
    with np.load(paths[0]) as npz:
        assert np.array_equal(npz['envelopes'], result.envelopes)
        assert np.array_equal(npz['removed'], result.removed([3.0]))
        assert float(npz['bandwidth_hz']) == 2.0 and list(npz['removed_orders']) == [3.0]
    with open(paths[1]) as stream:
        header = stream.readline().strip().split(',')
    assert header == ['time_s', 'angle_rad', 'speed_rpm', 'order_1.5_waveform',
                      'order_1.5_amplitude', 'order_1.5_phase_rad', 'order_3_waveform',
                      'order_3_amplitude', 'order_3_phase_rad', 'residual', 'removed']
    table = np.loadtxt(paths[1], delimiter=',', skiprows=1)
    assert table[:, 2] == pytest.approx(result.speed / RPM, rel=1e-9)
    assert table[:, 7] == pytest.approx(0.5, abs=1e-9)
    assert table[:, 8] == pytest.approx(math.pi / 2, abs=1e-9)
    assert table[:, 10] == pytest.approx(value - result.waveforms()[1], abs=1e-8)
    with pytest.raises(InputError) as error:
        write_vold_kalman(result, tmp_path / 'other', remove=[2.0])
    assert error.value.field == 'remove[0]'


@pytest.mark.parametrize('call, field, text', [
    (lambda t, a, x: vold_kalman(t, a[:-1], x, [1.5]), 'angle', 'samples'),
    (lambda t, a, x: vold_kalman(t, a, np.where(t > 0.5, np.inf, x), [1.5]), 'value', 'finite'),
    (lambda t, a, x: vold_kalman(t[::-1], a, x, [1.5]), 'time', 'increase'),
    (lambda t, a, x: vold_kalman(t, a, x, [1.5, 1001.0]), 'orders[1]', '(0, 1000]'),
    (lambda t, a, x: vold_kalman(t, a, x, [1.5, 0.0]), 'orders[1]', '(0, 1000]'),
    (lambda t, a, x: vold_kalman(t, a, x, [1.5, 1.5]), 'orders', 'distinct'),
    (lambda t, a, x: vold_kalman(t, a, x, []), 'orders', '1 to 32'),
    (lambda t, a, x: vold_kalman(t, a, x, [1.5], bandwidth_hz=0.0), 'bandwidth_hz', 'Hz'),
    (lambda t, a, x: vold_kalman(t, a, x, [1.5], bandwidth_hz=2e3), 'bandwidth_hz', '1000] Hz'),
    (lambda t, a, x: StreamingVoldKalman([1.5], filter_order=4), 'filter_order', '[1, 3]'),
    (lambda t, a, x: StreamingVoldKalman([1.5], look_ahead=-1.0), 'look_ahead', 's'),
    (lambda t, a, x: vold_kalman(t[:1], a[:1], x[:1], [1.5]), 'time', 'at least 2'),
])
def test_bad_input_names_the_field(call, field, text):
    t, angle = run_up(duration=1.0)
    with pytest.raises(InputError) as error:
        call(t, angle, np.cos(angle))
    assert error.value.field == field and text in error.value.message


def test_the_work_of_one_call_is_bounded(monkeypatch):
    from kdf_analysis.orders import vold_kalman as module
    monkeypatch.setattr(module, 'MAX_WORK', 1000)
    t, angle = run_up(duration=0.3)
    with pytest.raises(InputError) as error:
        vold_kalman(t, angle, np.cos(angle), [1.5, 3.0])
    assert error.value.field == 'value' and '1000' in error.value.message
