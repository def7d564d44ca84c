"""Two-axis antenna configs and the coupled velocity loops."""
from __future__ import annotations

import numpy as np
import pytest

from antid.analytical.antennas import AntennaConfig, MultiAxisConfig, SharedMode, load_antenna, load_axis
from antid.analytical.axes import coupled_velocity_loops
from antid.analytical.loop import velocity_loop
from antid.errors import AntidError
from antid.lti import mode_shapes

F_HZ = np.logspace(-2, np.log10(40.0), 400)


def _response(sys, f_hz=F_HZ):
    """C (jw I - A)^-1 B + D on a grid, solved per frequency: (n_f, p, m)."""
    s = 2j * np.pi * f_hz
    X = np.linalg.solve(s[:, None, None] * np.eye(sys.A.shape[0]) - sys.A,
                        np.broadcast_to(sys.B, (len(s), *sys.B.shape)))
    return sys.C @ X + sys.D


def _one_axis_toml(cfg: AntennaConfig) -> str:
    """``cfg`` written in the two-axis layout, with one axis."""
    lines = [f'name = "{cfg.name}"', f"sample_rate_hz = {cfg.sample_rate_hz}", f"[axes.{cfg.axis}]",
             f"inertia = {cfg.inertia!r}", f"[axes.{cfg.axis}.drive]"]
    lines += [f"{k} = {v!r}" for k, v in cfg.drive.as_dict().items()]
    for m in cfg.modes:
        lines += ["[[structure.modes]]", f"frequency_hz = {m.frequency_hz!r}", f"damping = {m.damping!r}",
                  f"modal_mass = {m.modal_mass!r}", f"pinion = {{{cfg.axis} = {m.pinion!r}}}",
                  f"encoder = {{{cfg.axis} = {m.encoder!r}}}"]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("name", ["dsn34", "dsn70"])
def test_one_axis_reduces_to_the_velocity_loop(tmp_path, name):
    cfg = load_antenna(name)
    path = tmp_path / f"{name}-1axis.toml"
    path.write_text(_one_axis_toml(cfg))
    one = load_antenna(path)
    assert isinstance(one, MultiAxisConfig) and one.axis_names == (cfg.axis,)
    assert one.single() == cfg.replace(source=str(path))
    loops, loop = coupled_velocity_loops(one), velocity_loop(cfg)
    prefix = cfg.prefix + "_"
    assert loops.input_labels == [prefix + s for s in loop.input_labels]
    assert loops.output_labels == [prefix + s for s in loop.output_labels]
    assert loops.nstates == loop.nstates
    H, H1 = _response(loops), _response(loop)
    np.testing.assert_allclose(H, H1, rtol=1e-9, atol=1e-9 * np.abs(H1).max(axis=0).min())
    # an AntennaConfig is taken as the one-axis config it is
    np.testing.assert_allclose(_response(coupled_velocity_loops(cfg)), H1, rtol=1e-12)


def test_uncoupled_axes_are_two_independent_velocity_loops():
    # every mode seen by one axis only: the loops are block-diagonal, each block its axis's loop
    two = load_antenna("dsn34-2axis")
    own = ["azimuth" if i % 2 else "elevation" for i in range(len(two.modes))]
    modes = [SharedMode(m.frequency_hz, m.damping, m.modal_mass, {a: m.pinion[a] * (a == o) for a in m.pinion},
                        {a: m.encoder[a] * (a == o) for a in m.encoder}) for m, o in zip(two.modes, own)]
    H = _response(coupled_velocity_loops(MultiAxisConfig(two.name, two.axes, tuple(modes), source="test")))
    for k, axis in enumerate(two.axis_names):
        alone = MultiAxisConfig("x", (two.axes[k],), tuple(
            SharedMode(m.frequency_hz, m.damping, m.modal_mass, {axis: m.pinion[axis]}, {axis: m.encoder[axis]})
            for m, o in zip(modes, own) if o == axis)).single()
        H1 = _response(velocity_loop(alone))
        rows = slice(3 * k, 3 * k + 3)
        np.testing.assert_allclose(H[:, rows][:, :, [k, 2 + k]], H1, rtol=1e-9, atol=1e-12)
        assert np.abs(H[:, rows][:, :, [1 - k, 3 - k]]).max() < 1e-12 * np.abs(H1).max()


def test_dsn34_2axis_is_the_antenna_of_the_brief():
    cfg = load_antenna("dsn34-2axis")
    assert cfg.axis_names == ("azimuth", "elevation") and cfg.sample_rate_hz == 200.0
    f = [m.frequency_hz for m in cfg.modes]
    assert len(f) == 8 and 1.3 <= min(f) and max(f) <= 5.1
    assert all(0.01 <= m.damping <= 0.03 for m in cfg.modes)
    # the azimuth axis keeps dsn34's modes and shapes
    az = {(m.frequency_hz, m.pinion["azimuth"], m.encoder["azimuth"]) for m in cfg.modes}
    assert {(m.frequency_hz, m.pinion, m.encoder) for m in load_antenna("dsn34").modes} <= az
    # a close pair: within one half-power bandwidth 2 zeta f of each other, give or take
    pairs = [(a, b) for a, b in zip(cfg.modes, cfg.modes[1:]) if b.frequency_hz - a.frequency_hz
             < 2 * (a.damping * a.frequency_hz + b.damping * b.frequency_hz)]
    assert len(pairs) >= 1
    # several seen by both axes: the weaker encoder value at least 30 % of the stronger
    shared = [m for m in cfg.modes if min(abs(v) for v in m.encoder.values())
              >= 0.3 * max(abs(v) for v in m.encoder.values())]
    assert len(shared) >= 4
    loops = coupled_velocity_loops(cfg)
    p = loops.poles()
    assert np.sum(p == 0) == 2 and np.all(p[p != 0].real < 0)


def _mode_term(m, i, j, f_hz):
    """The response of mode ``m``'s residue pair (output i, input j) at ``f_hz``."""
    s = -m.damping * 2 * np.pi * m.frequency_hz + 2j * np.pi * m.frequency_hz * np.sqrt(1 - m.damping**2)
    R = m.shape[i] * m.participation[j]
    jw = 2j * np.pi * f_hz
    return R / (jw - s) + np.conj(R) / (jw - np.conj(s))


def _isolated_shared_modes(modes):
    """Lightly damped (< 5 %) modes that both encoders see (|shape| >= 0.3 each) with no other pole
    damped below 10 % within 0.25 Hz: where one mode's residue is the response, near its peak."""
    out = []
    for m in modes:
        others = [o.frequency_hz for o in modes if o is not m and o.damping < 0.1]
        if (m.damping < 0.05 and np.min(np.abs(m.shape)) >= 0.3
                and min(abs(np.array(others) - m.frequency_hz)) > 0.25):
            out.append(m)
    return out


def test_an_axis_command_moves_the_other_encoder_as_the_mode_shapes_predict():
    loops = coupled_velocity_loops(load_antenna("dsn34-2axis"))
    enc = [loops.output_labels.index(n) for n in ("az_encoder", "el_encoder")]
    cmd = [loops.input_labels.index(n) for n in ("az_rate_cmd", "el_rate_cmd")]
    sub = loops[enc, cmd]
    modes = mode_shapes(sub.A, sub.B, sub.C)
    chosen = _isolated_shared_modes(modes)
    assert len(chosen) >= 3, [round(m.frequency_hz, 2) for m in modes]
    for m in chosen:
        f_peak = m.frequency_hz * np.sqrt(1 - m.damping**2)
        H = _response(sub, np.array([f_peak]))[0]
        for i, j in ((1, 0), (0, 1)):                      # el encoder / az command, az encoder / el command
            predicted = abs(_mode_term(m, i, j, f_peak))
            assert abs(H[i, j]) == pytest.approx(predicted, rel=0.2), (m.frequency_hz, i, j)
            assert abs(H[i, j]) > 0.1 * abs(H[j, j])        # coupling of tens of percent, not a trace


@pytest.mark.parametrize("text,match", [
    ("[axes.roll]\ninertia=1.0\n", r"unknown key axes\.roll"),
    ("[axes]\n", "axes needs at least one of azimuth, elevation"),
    ("axis='azimuth'\n[axes.azimuth]\ninertia=1.0\n", "unknown key axis "),
    ("[axes.azimuth]\ninertia=1.0\n[drive]\nk_g=1\n", "unknown key drive "),
    ("[axes.azimuth]\ninertia=-1.0\n", r"axes\.azimuth\.inertia must be a positive number"),
    ("[axes.azimuth]\n", r"missing key axes\.azimuth\.inertia"),
    ("[axes.azimuth]\ninertia=1.0\n[axes.azimuth.drive]\nk_x=1\n", r"axes\.azimuth\.drive: unknown drive parameter"),
    ("[axes.azimuth]\ninertia=1.0\n[structure]\ninertia=2.0\n", r"unknown key structure\.inertia"),
    ("[axes.azimuth]\ninertia=1.0\n[[structure.modes]]\nfrequency_hz=2\ndamping=0.01\nmodal_mass=1\n"
     "pinion=0.5\nencoder={azimuth=0.5}\n", r"structure\.modes\[0\]\.pinion must be a table of one value per axis"),
    ("[axes.azimuth]\ninertia=1.0\n[[structure.modes]]\nfrequency_hz=2\ndamping=0.01\nmodal_mass=1\n"
     "pinion={azimuth=0.5, elevation=0.1}\nencoder={azimuth=0.5}\n", r"unknown key structure\.modes\[0\]\.pinion\.el"),
    ("[axes.azimuth]\ninertia=1.0\n[[structure.modes]]\nfrequency_hz=2\ndamping=0.01\nmodal_mass=1\n"
     "encoder={azimuth=0.5}\n", r"missing table \[structure\.modes\[0\]\.pinion\]"),
    ("[axes.azimuth]\ninertia=1.0\n[[structure.modes]]\nfrequency_hz=2\ndamping=1.5\nmodal_mass=1\n"
     "pinion={azimuth=0.5}\nencoder={azimuth='x'}\n", r"structure\.modes\[0\]\.encoder\.azimuth must be a number"),
    ("[axes.azimuth]\ninertia=1.0\n[[structure.modes]]\nfrequency_hz=2\ndamping=1.5\nmodal_mass=1\n"
     "pinion={azimuth=0.5}\nencoder={azimuth=0.5}\n", r"structure\.modes\[0\] needs frequency_hz > 0"),
])
def test_two_axis_config_errors_name_file_and_key(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(AntidError, match=r"bad\.toml: .*" + match) as err:
        load_antenna(path)
    assert "\n" not in str(err.value)


def test_commands_of_one_axis_refuse_two_with_one_line():
    with pytest.raises(AntidError, match="built-in dsn34-2axis: describes the azimuth and elevation axes; "
                                         "antid model takes one"):
        load_axis("dsn34-2axis", "antid model")
    assert load_axis("dsn34", "antid model") == load_antenna("dsn34")


def test_cli_study_refuses_a_two_axis_antenna(capsys):
    # the drive study varies one axis's drive; ``antid model`` gives the coupled document instead
    from antid_cli import main
    assert main(["study", "dsn34-2axis", "--parameter", "k_g", "--factors", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: built-in dsn34-2axis: describes")
