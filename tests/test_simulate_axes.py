"""Two-axis field tests: the coupled loops simulated, logged and read back; their 2 x 2 FRF."""
from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.signal

import fieldlogs
from antid.analytical.antennas import load_antenna
from antid.errors import AntidError
from antid.lti import mode_shapes
from antid.simulate import SensorNoise, simulate_test, write_test

QUIET = SensorNoise(0.0, 0.0, 0.0)
AXES = ("azimuth", "elevation")
NPERSEG = 8192   # 41 s: 0.024 Hz lines, finer than the half-power bandwidth of the modes compared


@pytest.fixture(scope="module")
def cfg():
    return load_antenna("dsn34-2axis")


@pytest.fixture(scope="module")
def both(cfg):
    return simulate_test(cfg, duration_s=300.0, seed=2)


@pytest.fixture(scope="module")
def az_only(cfg):
    return simulate_test(cfg, duration_s=300.0, seed=5, excite="azimuth")


def _encoder_commands(test):
    """The discrete model's rate commands -> encoders (A, B, C), axes in order."""
    D = test.discrete
    cmd = [D.input_labels.index(test.label(a, "rate_cmd")) for a in test.axes]
    enc = [D.output_labels.index(test.label(a, "encoder")) for a in test.axes]
    return D.A, D.B[:, cmd], D.C[enc]


def _model_frf(test, f_hz):
    """Rate commands -> encoder differences (1 - z^-1) C (zI - A)^-1 B, (n_f, 2, 2)."""
    A, B, C = _encoder_commands(test)
    z = np.exp(2j * np.pi * f_hz / test.rate_hz)
    X = np.linalg.solve(z[:, None, None] * np.eye(A.shape[0]) - A, np.broadcast_to(B, (len(z), *B.shape)))
    return (C @ X) * (1 - 1 / z)[:, None, None]


def _encoder_difference(test, axis):
    # The difference removes the rigid-body integrator's drift; the command is aligned to it.
    return np.diff(test.signals[test.label(axis, "encoder")])


def test_clean_outputs_match_an_independent_zoh_simulation(cfg):
    test = simulate_test(cfg, duration_s=20.0, seed=1, noise=QUIET, encoder_bits=None, wind=2.0e4,
                         wind_corner_hz=1.0)
    sys = test.continuous
    dt = test.period_ns * 1e-9
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((sys.A, sys.B, sys.C, sys.D), dt, method="zoh")
    u = np.column_stack([test.inputs[name] for name in
                         ("az_rate_cmd", "el_rate_cmd", "az_wind_torque", "el_wind_torque")])
    assert sys.input_labels == ["az_rate_cmd", "el_rate_cmd", "az_wind_torque", "el_wind_torque"]
    _, y_ref, _ = scipy.signal.dlsim((Ad, Bd, Cd, Dd, dt), u)
    for j, name in enumerate(sys.output_labels):
        assert np.max(np.abs(test.clean[name] - y_ref[:, j])) < 1e-9 * np.max(np.abs(y_ref[:, j])), name
        assert np.array_equal(test.signals[name], test.clean[name]), name
    assert set(test.signals) == {f"{p}_{s}" for p in ("az", "el") for s in ("rate_cmd", "encoder", "tachometer",
                                                                             "current")}


def test_same_seed_same_test_and_streams_per_axis(cfg, az_only):
    a = simulate_test(cfg, duration_s=30.0, seed=4)
    b = simulate_test(cfg, duration_s=30.0, seed=4)
    for name in a.signals:
        assert np.array_equal(a.signals[name], b.signals[name]), name
    # each axis its own realisation, independent of the other's
    u_az, u_el = a.signals["az_rate_cmd"], a.signals["el_rate_cmd"]
    assert abs(np.corrcoef(u_az, u_el)[0, 1]) < 0.05
    # the azimuth axis's streams are the one-axis test's: its command is dsn34's of the same seed
    one = simulate_test(load_antenna("dsn34"), duration_s=30.0, seed=4)
    assert np.array_equal(u_az, one.signals["rate_cmd"])
    # exciting one axis only holds the other's command at 0 and changes no other realisation
    c = simulate_test(cfg, duration_s=30.0, seed=4, excite="azimuth")
    assert np.array_equal(c.signals["az_rate_cmd"], u_az) and not np.any(c.signals["el_rate_cmd"])
    for name in ("az_wind_torque", "el_wind_torque"):
        assert np.array_equal(c.inputs[name], a.inputs[name]), name
    noise, q = SensorNoise(), 2 * np.pi / 2**24
    for name, atol in (("el_encoder", q), ("az_tachometer", 1e-9 * noise.tachometer_rad_s),
                       ("el_current", 1e-9 * noise.current_a)):
        # the same noise (the encoder's quantised around another signal)
        assert np.allclose(c.signals[name] - c.clean[name], a.signals[name] - a.clean[name], rtol=0, atol=atol), name
    e = simulate_test(cfg, duration_s=30.0, seed=4, excite="elevation")
    assert not np.any(e.signals["az_rate_cmd"]) and np.array_equal(e.signals["el_rate_cmd"], u_el)
    assert az_only.excited == ("azimuth",) and az_only.axes == AXES


def test_chirp_sweeps_down_on_the_second_axis(cfg):
    test = simulate_test(cfg, duration_s=20.0, excitation="chirp", band=(0.1, 10.0))
    assert np.array_equal(test.signals["el_rate_cmd"], test.signals["az_rate_cmd"][::-1])
    alone = simulate_test(cfg, duration_s=20.0, excitation="chirp", band=(0.1, 10.0), excite="elevation")
    assert np.array_equal(alone.signals["el_rate_cmd"], test.signals["az_rate_cmd"])    # alone: up


def test_metadata_lists_both_axes(cfg):
    for excite, excited in (("both", "azimuth,elevation"), ("azimuth", "azimuth"), ("elevation", "elevation")):
        m = simulate_test(cfg, duration_s=5.0, excite=excite, excitation="multisine", band=(0.5, 10.0)).metadata
        assert (m["antenna"], m["axis"], m["excited"]) == ("dsn34-2axis", "azimuth,elevation", excited)
        assert m["input"] == "/az/rate_cmd,/el/rate_cmd" and m["output"] == "/az/encoder,/el/encoder"
        assert "excitation_period_samples" in m and all(isinstance(v, str) for v in m.values())
    # a one-axis antenna's metadata are as they were: no list, no "excited"
    m = simulate_test(load_antenna("dsn34"), duration_s=5.0).metadata
    assert m["input"] == "/az/rate_cmd" and "excited" not in m


def test_excite_must_name_an_axis_of_the_antenna(cfg):
    with pytest.raises(AntidError, match="excite must be both, azimuth or elevation, got 'roll'"):
        simulate_test(cfg, duration_s=5.0, excite="roll")
    with pytest.raises(AntidError, match="cannot excite the elevation axis: dsn34 has the azimuth axis only"):
        simulate_test(load_antenna("dsn34"), duration_s=5.0, excite="elevation")
    with pytest.raises(AntidError, match="has a wind torque per axis"):
        simulate_test(cfg, duration_s=5.0).wind_torque  # noqa: B018


@pytest.mark.parametrize("ros2", [False, True])
def test_written_log_reads_back(tmp_path, cfg, ros2):
    test = simulate_test(cfg, duration_s=4.0 if ros2 else 20.0, seed=3)
    path = tmp_path / "two.mcap"
    write_test(test, path, ros2=ros2)
    meta = fieldlogs.read_metadata(path)
    joints = "/joint_states:position[azimuth],/joint_states:position[elevation]"
    assert meta["input"] == "/az/rate_cmd,/el/rate_cmd" and meta["excited"] == "azimuth,elevation"
    assert meta["output"] == (joints if ros2 else "/az/encoder,/el/encoder")
    if ros2:
        selectors = {f"/joint_states:{field}[{a}]": test.label(a, name) for a in AXES
                     for field, name in (("position", "encoder"), ("velocity", "tachometer"), ("effort", "current"))}
        selectors.update({f"/{p}/rate_cmd": f"{p}_rate_cmd" for p in ("az", "el")})
    else:
        selectors = {topic: topic[1:].replace("/", "_") for topic in test.topics()}
    assert len(selectors) == 8
    rec = fieldlogs.read_signals(path, list(selectors))
    assert rec.t0_ns == test.t0_ns and rec.segments == [(0, test.n_samples)] and rec.rate_hz == pytest.approx(200.0)
    for selector, name in selectors.items():
        assert np.array_equal(rec.signals[selector], test.signals[name]), selector
    again = tmp_path / "again.mcap"
    write_test(simulate_test(cfg, duration_s=4.0 if ros2 else 20.0, seed=3), again, ros2=ros2)
    assert again.read_bytes() == path.read_bytes()


def test_the_held_command_is_recorded(tmp_path, cfg):
    test = simulate_test(cfg, duration_s=20.0, seed=3, excite="elevation")
    path = tmp_path / "el.mcap"
    write_test(test, path)
    info = fieldlogs.inspect_log(path)
    counts = {c.topic: c.message_count for c in info.channels}
    assert set(counts) == set(test.topics()) and len(set(counts.values())) == 1
    moving = [t for t in test.topics() if t != "/az/rate_cmd"]
    rec = fieldlogs.read_signals(path, moving)
    for topic in moving:
        assert np.array_equal(rec.signals[topic], test.topics()[topic]), topic
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        held = [v for _, _, msg in make_reader(f).iter_messages(topics=["/az/rate_cmd"])
                for v in json.loads(msg.data)["values"]]
    assert len(held) == test.n_samples and not any(held)


def test_two_by_two_frf_matches_the_model_where_coherent(both):
    """H1 with both inputs, H = G_yu G_uu^-1 per line (scipy's cross-spectra), against the true
    discrete model; the error is judged by H1's own standard error (the output noise left after
    both inputs, through [G_uu^-1]_jj, over the Welch averages)."""
    fs = both.rate_hz
    u = [both.signals[both.label(a, "rate_cmd")][1:] for a in AXES]
    y = [_encoder_difference(both, a) for a in AXES]

    def csd(a, b):
        return scipy.signal.csd(a, b, fs=fs, nperseg=NPERSEG)

    f = csd(u[0], u[0])[0]
    Guu = np.moveaxis(np.array([[csd(u[j], u[k])[1] for j in range(2)] for k in range(2)]), -1, 0)   # [f, k, j]
    Gyu = np.moveaxis(np.array([[csd(u[j], y[i])[1] for j in range(2)] for i in range(2)]), -1, 0)   # [f, i, j]
    Gyy = np.array([csd(y[i], y[i])[1].real for i in range(2)]).T
    inv = np.linalg.inv(Guu)
    H = Gyu @ inv
    coherence = np.einsum("fij,fjk,fik->fi", Gyu, inv, Gyu.conj()).real / Gyy      # multiple coherence
    n_avg = 2 * len(u[0]) // NPERSEG - 1
    band = (f > 0.1) & (f < 15.0)
    Hm = _model_frf(both, np.where(band, f, 1.0))
    for i in range(2):
        coherent = band & (coherence[:, i] > 0.5)
        assert coherent.sum() > 0.95 * band.sum()
        for j in range(2):
            sigma = np.sqrt(Gyy[:, i] * (1 - coherence[:, i]) * inv[:, j, j].real / n_avg)
            z = np.abs(H[:, i, j] - Hm[:, i, j])[coherent] / sigma[coherent]
            assert np.median(z) < 1.5 and z.max() < 6.0, (i, j, np.median(z), z.max())
        # and the axis's own response to a few per cent
        rel = np.abs(H[:, i, i] - Hm[:, i, i])[coherent] / np.abs(Hm[:, i, i])[coherent]
        assert np.median(rel) < 0.03


def test_azimuth_command_moves_the_elevation_encoder_at_the_shared_modes(az_only):
    """One axis excited: the other's encoder answers at the shared modes as the truth's shapes say
    (the residue pair shape_el participation_az of each mode, alone near its peak)."""
    fs = az_only.rate_hz
    u, y = az_only.signals["az_rate_cmd"][1:], _encoder_difference(az_only, "elevation")
    f, Puy = scipy.signal.csd(u, y, fs=fs, nperseg=NPERSEG)
    _, Puu = scipy.signal.welch(u, fs=fs, nperseg=NPERSEG)
    _, coh = scipy.signal.coherence(u, y, fs=fs, nperseg=NPERSEG)
    A, B, C = _encoder_commands(az_only)
    modes = mode_shapes(A, B, C, 1.0 / fs)
    checked = []
    for m in modes:
        others = [o.frequency_hz for o in modes if o is not m and o.damping < 0.1]
        if not (m.damping < 0.05 and np.min(np.abs(m.shape)) >= 0.3 and min(abs(np.array(others) - m.frequency_hz))
                > 0.25):
            continue                                   # not a lightly damped, isolated mode both encoders see
        s = 2 * np.pi * m.frequency_hz * (-m.damping + 1j * np.sqrt(1 - m.damping**2))
        k = int(np.argmin(np.abs(f - s.imag / (2 * np.pi))))
        if coh[k] < 0.9:
            continue
        z, lam = np.exp(2j * np.pi * f[k] / fs), np.exp(s / fs)
        R = m.shape[1] * m.participation[0]
        predicted = abs(R / (z - lam) + np.conj(R) / (z - np.conj(lam))) * abs(1 - 1 / z)
        assert abs(Puy[k] / Puu[k]) == pytest.approx(predicted, rel=0.2), m.frequency_hz
        checked.append(m.frequency_hz)
    assert len(checked) >= 2, checked
    assert not np.any(az_only.signals["el_rate_cmd"])


def test_cli_simulate_two_axes(tmp_path, capsys):
    from antid_cli import main

    out = tmp_path / "two.mcap"
    assert main(["simulate", "dsn34-2axis", "-o", str(out), "--excite", "azimuth", "--duration", "10"]) == 0
    text = capsys.readouterr().out
    assert "dsn34-2axis azimuth and elevation (excited: azimuth)" in text and "2000 samples" in text
    assert fieldlogs.read_metadata(out)["excited"] == "azimuth"
    assert main(["simulate", "dsn34", "-o", str(tmp_path / "x.mcap"), "--excite", "elevation"]) == 2
    assert capsys.readouterr().err.strip() == ("error: cannot excite the elevation axis: dsn34 has the azimuth "
                                               "axis only")
