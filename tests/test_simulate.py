"""Field-test simulator: against independent simulations, noise levels, determinism, logs, CLI."""
from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest
import scipy.signal

from antid.errors import AntidError
from antid.lti import simulate_discrete
from antid.simulate import SensorNoise, simulate_loop, simulate_test, write_test

QUIET = SensorNoise(0.0, 0.0, 0.0)


def small_loop() -> control.StateSpace:
    """A velocity loop with the contract's inputs/outputs: rigid integrator + one mode + a current lag.

    States: axis angle θ, axis rate ω, modal coordinate q and rate q̇ (2.5 Hz, ζ = 0.02), motor
    current i (10 ms lag of a proportional rate controller). The encoder sees θ plus the mode's
    share, the tachometer ω plus a share of q̇.
    """
    J, k_t, k_o, tau = 4.0e6, 2500.0, 4.0e7, 0.01
    wn, zeta, phi, b = 2 * np.pi * 2.5, 0.02, 0.3, 5.0e-7
    A = np.zeros((5, 5))
    B = np.zeros((5, 2))
    A[0, 1], A[0, 3] = 1.0, phi
    A[1, 4], B[1, 1] = k_t / J, 1.0 / J
    A[2, 3] = 1.0
    A[3, 2], A[3, 3], A[3, 4], B[3, 1] = -wn**2, -2 * zeta * wn, b * k_t, b
    A[4, 1], A[4, 3], A[4, 4], B[4, 0] = -k_o / (k_t * tau), -0.5 * k_o / (k_t * tau), -1 / tau, k_o / (k_t * tau)
    C = np.zeros((3, 5))
    C[0, 0], C[1, 1], C[1, 3], C[2, 4] = 1.0, 1.0, 0.5, 1.0
    return control.ss(A, B, C, 0, inputs=["rate_cmd", "wind_torque"], outputs=["encoder", "tachometer", "current"])


def run(**options):
    options.setdefault("duration_s", 30.0)
    return simulate_loop(small_loop(), antenna="TEST-1", axis="azimuth", **options)


def _random_system(rng, n):
    A = rng.normal(size=(n, n))
    A *= 0.98 / np.abs(np.linalg.eigvals(A)).max()
    A[0] = 0.0
    A[0, 0] = 1.0  # an integrator, as in rate command -> encoder angle
    return A


def _defective_system(rng, n):
    # A double integrator (Jordan block at z = 1) and a repeated, lightly damped pair, mixed by
    # a random similarity: eigenvalues that no eigenvector basis separates.
    r, w = 0.999, 0.05
    rot = r * np.array([[np.cos(w), -np.sin(w)], [np.sin(w), np.cos(w)]])
    J = np.zeros((n, n))
    J[:2, :2] = [[1.0, 1.0], [0.0, 1.0]]
    J[2:4, 2:4] = J[4:6, 4:6] = rot
    J[2:4, 4:6] = np.eye(2)
    J[6:, 6:] = np.diag(rng.uniform(-0.9, 0.9, n - 6))
    V = rng.normal(size=(n, n))
    return V @ J @ np.linalg.inv(V)


# The lifted recursion forms A^j explicitly: for the defective, non-normal system the
# rounding of those powers (~ L eps cond(V)^2) is ~4e-9 of a quadratically growing output.
@pytest.mark.parametrize("make, rtol", [(_random_system, 1e-9), (_defective_system, 1e-8)])
def test_simulate_discrete_matches_dlsim_across_blocks(make, rtol):
    rng = np.random.default_rng(0)
    n = 8
    A = make(rng, n)
    B, C, D = rng.normal(size=(n, 2)), rng.normal(size=(3, n)), rng.normal(size=(3, 2))
    u, x0 = rng.normal(size=(3000, 2)), rng.normal(size=n)
    _, y_ref, _ = scipy.signal.dlsim((A, B, C, D, 1.0), u, x0=x0)
    y = simulate_discrete(A, B, C, D, u, x0, block=97)  # many blocks: states carried across
    assert np.max(np.abs(y - y_ref)) < rtol * np.max(np.abs(y_ref))


def test_noiseless_outputs_match_an_independent_zoh_simulation():
    test = run(excitation="multisine", noise=QUIET, encoder_bits=None, wind=3.0e4, wind_corner_hz=0.5)
    sys = small_loop()
    dt = test.period_ns * 1e-9
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((sys.A, sys.B, sys.C, sys.D), dt, method="zoh")
    u = np.column_stack([test.signals["rate_cmd"], test.wind_torque])
    _, y_ref, _ = scipy.signal.dlsim((Ad, Bd, Cd, Dd, dt), u)
    for j, name in enumerate(("encoder", "tachometer", "current")):
        scale = np.max(np.abs(y_ref[:, j]))
        assert np.max(np.abs(test.clean[name] - y_ref[:, j])) < 1e-9 * scale, name
        assert np.array_equal(test.signals[name], test.clean[name]), name  # no noise, no quantisation
    # The true discrete model is the ZOH sampling of the loop.
    assert np.allclose(test.discrete.A, Ad, rtol=1e-12, atol=1e-14) and test.discrete.dt == dt


def test_noise_levels_and_quantisation_are_as_configured():
    noise = SensorNoise(encoder_rad=2e-6, tachometer_rad_s=5e-5, current_a=0.2)
    bits = 22
    test = run(noise=noise, encoder_bits=bits, duration_s=60.0)
    q = 2 * np.pi / 2**bits
    enc = test.signals["encoder"]
    assert np.allclose(enc / q, np.round(enc / q), atol=1e-6)  # on the encoder's grid
    # Quantisation adds q²/12 to the white noise's variance.
    assert np.std(enc - test.clean["encoder"]) == pytest.approx(math.hypot(2e-6, q / math.sqrt(12)), rel=0.1)
    assert np.std(test.signals["tachometer"] - test.clean["tachometer"]) == pytest.approx(5e-5, rel=0.1)
    assert np.std(test.signals["current"] - test.clean["current"]) == pytest.approx(0.2, rel=0.1)


def test_wind_gust_has_the_configured_rms_and_spectrum():
    fc = 2.0
    test = run(wind=1.0e4, wind_corner_hz=fc, duration_s=120.0)
    w = test.wind_torque
    assert np.sqrt(np.mean(w**2)) == pytest.approx(1.0e4, rel=1e-9)
    # One-sided PSD σ² (1 + (f/fc)²)⁻² / (π fc / 4): flat below the corner, f⁻⁴ above.
    f, p = scipy.signal.welch(w, 200.0, nperseg=2048)
    truth = 1.0e8 / (1 + (f / fc) ** 2) ** 2 / (np.pi * fc / 4)
    for lo, hi in ((0.2, 1.0), (1.5, 2.5), (4.0, 8.0)):
        band = (f >= lo) & (f <= hi)
        assert p[band].mean() == pytest.approx(truth[band].mean(), rel=0.15), (lo, hi)


def test_defaults_keep_the_dsn34_encoder_well_above_noise_and_wind():
    """Calm-day defaults: the excitation's encoder response beats noise + wind by 10 dB in 0.1-15 Hz."""
    from antid.analytical.antennas import load_antenna

    cfg = load_antenna("dsn34")
    full = simulate_test(cfg)
    bare = simulate_test(cfg, noise=QUIET, encoder_bits=None, wind=0.0)  # same seed: same excitation
    f, p_resp = scipy.signal.welch(bare.signals["encoder"], full.rate_hz, nperseg=4096)
    _, p_dist = scipy.signal.welch(full.signals["encoder"] - bare.signals["encoder"], full.rate_hz, nperseg=4096)
    for lo, hi in ((0.1, 0.2), (0.2, 0.5), (0.5, 1), (1, 2), (2, 5), (5, 10), (10, 15)):
        band = (f >= lo) & (f <= hi)
        assert p_resp[band].sum() > 10 * p_dist[band].sum(), (lo, hi)


def test_same_seed_same_test_and_streams_are_independent():
    a, b, c = run(seed=4), run(seed=4), run(seed=5)
    for name in a.signals:
        assert np.array_equal(a.signals[name], b.signals[name]), name
        assert not np.array_equal(a.signals[name], c.signals[name]), name
    # Another excitation leaves the sensor-noise realisation unchanged.
    d = run(seed=4, excitation="chirp")
    noise_a, noise_d = (t.signals["current"] - t.clean["current"] for t in (a, d))
    assert np.allclose(noise_a, noise_d, rtol=0, atol=1e-9) and not np.allclose(a.clean["current"], d.clean["current"])


def test_metadata_names_the_test():
    test = run(excitation="multisine", amplitude=0.02, band=(0.1, 10.0), rate_hz=250.0, seed=9)
    m = test.metadata
    expected = {"antenna": "TEST-1", "axis": "azimuth", "loop": "velocity", "excitation": "multisine",
                "input": "/az/rate_cmd", "output": "/az/encoder", "sample_rate_hz": "250", "seed": "9"}
    assert {k: m[k] for k in expected} == expected
    assert all(isinstance(v, str) for v in m.values())
    p = int(m["excitation_period_samples"])
    assert p == test.excitation_period and 250.0 / p <= 0.1
    k0, k1 = (int(x) for x in m["excitation_lines"].split("-"))
    assert k0 * 250.0 / p >= 0.1 and k1 * 250.0 / p <= 10.0 and (k1 - k0 + 1) == test.excitation_lines.size
    el = simulate_loop(small_loop(), antenna="X", axis="elevation", duration_s=5.0)
    assert set(el.topics()) == {"/el/rate_cmd", "/el/encoder", "/el/tachometer", "/el/current"}


@pytest.mark.parametrize("options, match", [
    (dict(duration_s=-1.0), "duration"),
    (dict(rate_hz=0.0), "sample rate"),
    (dict(duration_s=0.01), "at least 16"),
    (dict(band=(0.05, 150.0)), "band"),
    (dict(encoder_bits=4), "encoder bits"),
    (dict(wind=-1.0), "wind"),
    (dict(excitation="sweep"), "unknown excitation"),
    (dict(noise_kwargs=dict(encoder_rad=-1.0)), "noise"),
])
def test_bad_options_raise_antid_error(options, match):
    with pytest.raises(AntidError, match=match):
        if "noise_kwargs" in options:
            SensorNoise(**options["noise_kwargs"])
        else:
            run(**options)


def test_wrong_system_is_rejected():
    sys = control.ss([[0.0]], [[1.0]], [[1.0]], 0, inputs=["u"], outputs=["y"])
    with pytest.raises(AntidError, match="rate_cmd"):
        simulate_loop(sys, antenna="X", axis="azimuth", duration_s=5.0)
    with pytest.raises(AntidError, match="axis"):
        simulate_loop(small_loop(), antenna="X", axis="roll", duration_s=5.0)


def test_progress_is_reported_up_to_one():
    seen = []
    run(duration_s=800.0, progress=lambda f, msg: seen.append(f))
    assert len(seen) >= 3 and seen == sorted(seen) and seen[-1] == 1.0


def _read_ros2(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for _, channel, message, ros in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, ros))
    return out, meta


def test_ros2_log_reads_back_to_the_same_samples(tmp_path):
    test = run(duration_s=2.0, excitation="prbs")
    path = tmp_path / "ros2.mcap"
    write_test(test, path, compression="lz4", ros2=True)
    topics, meta = _read_ros2(path)
    assert meta["antid.test"]["output"] == "/joint_states:position[azimuth]"
    assert meta["antid.test"]["input"] == "/az/rate_cmd"
    t = test.t0_ns + test.period_ns * np.arange(test.n_samples)
    cmd = topics["/az/rate_cmd"]
    assert np.array_equal([lt for lt, _ in cmd], t)
    assert np.array_equal([m.data for _, m in cmd], test.signals["rate_cmd"])
    js = topics["/joint_states"]
    assert all(m.name == ["azimuth"] for _, m in js)
    assert np.array_equal([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in js], t)
    for field, name in (("position", "encoder"), ("velocity", "tachometer"), ("effort", "current")):
        assert np.array_equal([getattr(m, field)[0] for _, m in js], test.signals[name]), field
    import fieldlogs

    selectors = {"/az/rate_cmd": "rate_cmd", "/joint_states:position[azimuth]": "encoder",
                 "/joint_states:velocity[azimuth]": "tachometer", "/joint_states:effort[azimuth]": "current"}
    rec = fieldlogs.read_signals(path, list(selectors))
    assert rec.t0_ns == test.t0_ns and rec.segments == [(0, test.n_samples)]
    for selector, name in selectors.items():
        assert np.array_equal(rec.signals[selector], test.signals[name]), selector


def test_write_test_rejects_unknown_compression(tmp_path):
    with pytest.raises(AntidError, match="compression"):
        write_test(run(duration_s=1.0), tmp_path / "x.mcap", compression="gzip")
    assert not any(tmp_path.iterdir())  # nothing half-written


def _read_native_bare(path):
    """Samples of every antid.SampleBlock channel, by the bare mcap reader (no fieldlogs)."""
    from mcap.reader import make_reader

    blocks: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            assert schema.name == "antid.SampleBlock" and channel.message_encoding == "json"
            blocks.setdefault(channel.topic, []).append(json.loads(message.data))
    out = {}
    for topic, bs in blocks.items():
        t = np.concatenate([b["t0_ns"] + b["period_ns"] * np.arange(len(b["values"])) for b in bs])
        out[topic] = (t, np.concatenate([b["values"] for b in bs]))
    return out, meta


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_native_log_round_trips_through_fieldlogs_and_bare_mcap(tmp_path, compression):
    import fieldlogs

    test = run(duration_s=20.0, excitation="white_noise", seed=3)
    path = tmp_path / "test.mcap"
    write_test(test, path, compression=compression)
    channels, meta = _read_native_bare(path)
    assert meta["antid.test"] == test.metadata
    t = test.t0_ns + test.period_ns * np.arange(test.n_samples)
    for topic, values in test.topics().items():
        assert np.array_equal(channels[topic][0], t) and np.array_equal(channels[topic][1], values), topic
    rec = fieldlogs.read_signals(path, list(test.topics()))
    assert rec.rate_hz == pytest.approx(200.0) and rec.t0_ns == test.t0_ns and rec.metadata == test.metadata
    assert rec.segments == [(0, test.n_samples)]
    for topic, values in test.topics().items():
        assert np.array_equal(rec.signals[topic], values), topic


def test_written_log_is_deterministic(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    write_test(run(seed=11, duration_s=10.0), a)
    write_test(run(seed=11, duration_s=10.0), b)
    assert a.read_bytes() == b.read_bytes()


def test_cli_simulate_writes_a_log_and_summarises(tmp_path, capsys):
    from antid_cli import main

    out = tmp_path / "dsn34.mcap"
    code = main(["simulate", "dsn34", "-o", str(out), "--excitation", "multisine", "--duration", "20",
                 "--rate", "200", "--seed", "2", "--band", "0.1,15", "--noise", "encoder=2e-6", "--wind", "0"])
    captured = capsys.readouterr()
    assert code == 0 and out.stat().st_size > 0, captured.err
    assert "4000 samples" in captured.out and f"{out.stat().st_size / 1e6:.2f} MB" in captured.out
    channels, meta = _read_native_bare(out)
    assert sorted(channels) == ["/az/current", "/az/encoder", "/az/rate_cmd", "/az/tachometer"]
    m = meta["antid.test"]
    assert (m["excitation"], m["seed"], m["excitation_band_hz"], m["noise_encoder_rad"], m["wind_torque_rms_nm"]) == (
        "multisine", "2", "0.1,15", "2e-06", "0")


def test_cli_simulate_ros2(tmp_path, capsys):
    from antid_cli import main

    out = tmp_path / "ros2.mcap"
    assert main(["simulate", "dsn34", "-o", str(out), "--duration", "1", "--ros2", "--compression", "none"]) == 0
    topics, meta = _read_ros2(out)
    assert len(topics["/joint_states"]) == len(topics["/az/rate_cmd"]) == 200
    assert "ROS 2" in capsys.readouterr().out


@pytest.mark.parametrize("argv, match", [
    (["--band", "5"], "--band"),
    (["--band", "5,2"], "band"),
    (["--duration", "-3"], "duration"),
    (["--noise", "encoder=abc"], "--noise"),
    (["--noise", "gyro=1"], "--noise"),
    (["--encoder-bits", "many"], "--encoder-bits"),
    (["--rate", "0"], "sample rate"),
    (["--excitation", "step"], "invalid choice"),
])
def test_cli_simulate_bad_options_exit_2(tmp_path, capsys, argv, match):
    from antid_cli import main

    out = tmp_path / "bad.mcap"
    try:
        code = main(["simulate", "dsn34", "-o", str(out), "--duration", "2", *argv])
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1 and match in err
    assert not out.exists()


def test_cli_simulate_unknown_antenna_exit_2(tmp_path, capsys):
    from antid_cli import main

    assert main(["simulate", str(tmp_path / "missing.toml"), "-o", str(tmp_path / "x.mcap")]) == 2
    assert capsys.readouterr().err.startswith("error:")


def test_simulate_discrete_reuses_a_system_s_operators_only_for_that_system():
    # the lifted operators are kept per system and block length: a second record of the same
    # system reuses them (a hit), the same matrices changed in place and another block length
    # do not (a miss each), and every result is dlsim's
    from antid import lti
    rng = np.random.default_rng(1)
    n = 6
    A = _random_system(rng, n)
    B, C, D = rng.normal(size=(n, 1)), rng.normal(size=(1, n)), rng.normal(size=(1, 1))
    lookups = []
    for step in range(4):
        if step == 2:
            A *= 0.97                                  # same array, new system
        u = rng.normal(size=(700 + 50 * step, 1))
        block = 64 if step < 3 else 33
        _, y_ref, _ = scipy.signal.dlsim((A, B, C, D, 1.0), u)
        before = lti.lifted_cache_info()
        y = simulate_discrete(A, B, C, D, u, block=block)
        after = lti.lifted_cache_info()
        lookups.append((after.hits - before.hits, after.misses - before.misses))
        assert np.max(np.abs(y - y_ref)) < 1e-9 * np.max(np.abs(y_ref)), step
    assert lookups == [(0, 1), (1, 0), (0, 1), (0, 1)], lookups


def test_a_batch_of_records_is_each_record_simulated_alone():
    # (records, samples, inputs) with one x0 per record: each row is dlsim of its record, and
    # the same as simulating it alone; a single x0 is shared by every record
    rng = np.random.default_rng(3)
    n = 6
    A = _random_system(rng, n)
    B, C, D = rng.normal(size=(n, 2)), rng.normal(size=(3, n)), rng.normal(size=(3, 2))
    u, x0 = rng.normal(size=(4, 500, 2)), rng.normal(size=(4, n))
    y = simulate_discrete(A, B, C, D, u, x0, block=33)
    assert y.shape == (4, 500, 3)
    for k in range(4):
        _, y_ref, _ = scipy.signal.dlsim((A, B, C, D, 1.0), u[k], x0=x0[k])
        assert np.max(np.abs(y[k] - y_ref)) < 1e-9 * np.max(np.abs(y_ref))
        np.testing.assert_allclose(y[k], simulate_discrete(A, B, C, D, u[k], x0[k], block=33), rtol=0, atol=1e-12)
    shared = simulate_discrete(A, B, C, D, u, x0[0], block=33)
    np.testing.assert_allclose(shared[2], simulate_discrete(A, B, C, D, u[2], x0[0], block=33), rtol=0, atol=1e-12)
