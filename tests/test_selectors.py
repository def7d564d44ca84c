"""Several selectors: ``fieldlogs.parse_selectors`` and the ``--input`` / ``--output`` flags that use it."""
from __future__ import annotations

import doctest
import json

import numpy as np
import pytest

import fieldlogs.selectors
from antid.errors import AntidError
from antid_cli import INTERNAL_ERROR, main
from fieldlogs import FieldLogError, parse_selector, parse_selectors, write_log


def test_the_module_examples_run():
    assert doctest.testmod(fieldlogs.selectors, optionflags=doctest.ELLIPSIS).failed == 0


@pytest.mark.parametrize("seed", range(5))
def test_any_split_into_flags_and_comma_lists_gives_the_selectors_back_in_order(seed):
    rng = np.random.default_rng(seed)
    sels = [f"/{rng.choice(['az', 'el'])}{k}/{rng.choice(['rate_cmd', 'encoder'])}" for k in range(6)]
    sels += ["/joint_states:position[azimuth,el]", "/js:velocity"]
    order = [sels[k] for k in rng.permutation(len(sels))]
    ins, outs = order[:4], order[4:]

    def flags(names):  # cut into repeated flags of comma lists, with blanks around the items
        cuts = sorted(rng.choice(np.arange(1, len(names)), size=rng.integers(0, len(names)), replace=False))
        parts = np.split(np.array(names, dtype=object), cuts)
        return [",".join(" " * rng.integers(3) + s + " " * rng.integers(3) for s in p) for p in parts]

    assert parse_selectors(flags(ins), flags(outs)) == (ins, outs)
    assert parse_selectors(",".join(ins), ",".join(outs)) == (ins, outs)        # metadata strings
    assert parse_selectors(None, []) == ([], [])


def test_items_are_the_canonical_selector_text():
    raw = ["  /az/encoder ", "/js:position [x]", "/js:velocity[az] "]
    assert parse_selectors(raw, None)[0] == [str(parse_selector(s)) for s in raw]


@pytest.mark.parametrize("inputs, outputs, words", [
    ("/u,,/v", "/y", "log.mcap: input '/u,,/v' has an empty item"),
    ("/u,", "/y", "input '/u,' has an empty item"),
    (",/u", "/y", "input ',/u' has an empty item"),
    ("/u", ["/y", " "], "output ' ' has an empty item"),
    (["/u", ""], "/y", "input '' has an empty item"),
    (["/u", " /u"], "/y", "input /u named twice"),
    ("/u", "/y,/z,/y", "output /y named twice"),
    ("/u,/v", ["/y", "/v "], "input and output are the same signal /v"),
])
def test_bad_lists_are_one_line_errors_naming_the_signal(inputs, outputs, words):
    with pytest.raises(FieldLogError) as exc:
        parse_selectors(inputs, outputs, where="log.mcap: ")
    assert words in str(exc.value) and str(exc.value).startswith("log.mcap: ") and "\n" not in str(exc.value)


def test_the_cli_names_its_flags():
    with pytest.raises(FieldLogError, match=r"--input and --output are the same signal /a"):
        parse_selectors(["/a"], ["/a"], names=("--input", "--output"))


# --- the commands --------------------------------------------------------------------------------

@pytest.fixture
def tiny_log(tmp_path):
    rng = np.random.default_rng(0)
    path = tmp_path / "tiny.mcap"
    write_log(path, {t: (0, 5_000_000, rng.standard_normal(400))
                     for t in ("/az/rate_cmd", "/az/encoder", "/el/rate_cmd", "/el/encoder")},
              {"input": "/az/rate_cmd", "output": "/az/encoder", "sample_rate_hz": "200"})
    return path


def _run(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    return code, capsys.readouterr().err.strip().splitlines()


@pytest.mark.parametrize("flags, words", [
    (["--input", "/az/rate_cmd", "--input", "/az/rate_cmd"], "--input /az/rate_cmd named twice"),
    (["--input", "/az/rate_cmd,/el/rate_cmd", "--output", "/el/rate_cmd"],
     "--input and --output are the same signal /el/rate_cmd"),
    (["--output", "/az/encoder,"], "--output '/az/encoder,' has an empty item"),
    (["--input", "/az/nope", "--output", "/az/encoder"], "/az/nope"),     # not in the log: as before
])
@pytest.mark.parametrize("command", ["identify", "validate"])
def test_bad_selector_flags_exit_2_with_one_line(tiny_log, tmp_path, capsys, command, flags, words):
    if command == "identify":
        argv = ["identify", str(tiny_log), "-o", str(tmp_path / "m.json")]
    else:
        from antid.analytical.antennas import load_antenna
        from antid.analytical.loop import analytical_document
        analytical_document(load_antenna("dsn34")).save(tmp_path / "dsn34.json")
        argv = ["validate", str(tiny_log), str(tmp_path / "dsn34.json")]
    code, err = _run(argv + flags, capsys)
    assert code == 2 and len(err) == 1 and err[0].startswith("error: ") and words in err[0], err


def test_identify_passes_one_selector_as_before_and_several_as_lists(tiny_log, tmp_path, capsys, monkeypatch):
    import antid.identification.multichannel as multichannel

    calls = []

    def identify_logs(paths, input=None, output=None, **kw):
        calls.append((input, output))
        raise AntidError("stop here")

    monkeypatch.setattr(multichannel, "identify_logs", identify_logs)
    out = ["-o", str(tmp_path / "m.json")]
    for flags in ([], ["--input", " /az/rate_cmd"], ["--input", "/az/rate_cmd", "--output", "/az/encoder"],
                  ["--input", "/az/rate_cmd,/el/rate_cmd"],
                  ["--input", "/az/rate_cmd", "--input", "/el/rate_cmd", "--output", "/az/encoder,/el/encoder"]):
        assert _run(["identify", str(tiny_log), *flags, *out], capsys) == (2, ["error: stop here"])
    assert calls == [(None, None), ("/az/rate_cmd", None), ("/az/rate_cmd", "/az/encoder"),
                     (["/az/rate_cmd", "/el/rate_cmd"], None),
                     (["/az/rate_cmd", "/el/rate_cmd"], ["/az/encoder", "/el/encoder"])]


def test_metadata_lists_are_parsed_with_the_same_rules(tmp_path, capsys):
    from antid.identification.pipeline import identify_logs
    rng = np.random.default_rng(1)
    path = tmp_path / "meta.mcap"
    write_log(path, {t: (0, 5_000_000, rng.standard_normal(400)) for t in ("/u", "/y")},
              {"input": "/u,", "output": "/y", "sample_rate_hz": "200"})
    with pytest.raises(AntidError, match=r"meta\.mcap: input '/u,' has an empty item"):
        identify_logs([path])
    code, err = _run(["identify", str(path), "-o", str(tmp_path / "m.json")], capsys)
    assert code == 2 and len(err) == 1 and "meta.mcap: input '/u,' has an empty item" in err[0]


# --- several inputs and outputs: the library path lands separately --------------------------------

@pytest.fixture(scope="module")
def two_axis_log(tmp_path_factory):
    """Two independent dsn34 axes in one log: az and el each excited by their own white noise."""
    from antid.analytical.antennas import load_antenna
    from antid.simulate import simulate_test
    cfg = load_antenna("dsn34")
    path = tmp_path_factory.mktemp("mimo") / "two_axes.mcap"
    channels = {}
    for axis, seed in (("az", 1), ("el", 2)):
        test = simulate_test(cfg, excitation="white_noise", duration_s=120.0, rate_hz=200.0, seed=seed, wind=150.0)
        channels |= {f"/{axis}/{name}": (0, 5_000_000, test.signals[name]) for name in ("rate_cmd", "encoder")}
    write_log(path, channels, {"input": "/az/rate_cmd,/el/rate_cmd", "output": "/az/encoder,/el/encoder",
                               "sample_rate_hz": "200"})
    return cfg, path


def test_several_selectors_are_never_an_internal_error(two_axis_log, tmp_path, capsys):
    _, log = two_axis_log
    for argv in (["identify", str(log), "-o", str(tmp_path / "m.json")],
                 ["identify", str(log), "--input", "/az/rate_cmd", "--input", "/el/rate_cmd", "-o",
                  str(tmp_path / "m2.json")]):
        code, err = _run(argv, capsys)
        assert code != INTERNAL_ERROR and (code == 0 or len(err) == 1), err


def test_identify_two_inputs_two_outputs(two_axis_log, tmp_path, capsys):
    from antid.analytical.loop import rate_to_encoder
    from antid.analytical.modal import discretize
    cfg, log = two_axis_log
    out = tmp_path / "mimo.json"
    assert main(["identify", str(log), "--input", "/az/rate_cmd", "--input", "/el/rate_cmd",
                 "--output", "/az/encoder,/el/encoder", "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["schema"] == "antid.model/2"
    assert [s["selector"] for s in doc["inputs"]] == ["/az/rate_cmd", "/el/rate_cmd"]
    assert [s["selector"] for s in doc["outputs"]] == ["/az/encoder", "/el/encoder"]
    A, B, C, D = (np.array(doc["discrete"][k], dtype=float) for k in "ABCD")
    assert B.shape[1] == 2 and C.shape[0] == 2
    dt = doc["sample_time_s"]
    f = np.linspace(0.2, 10, 200)
    z = np.exp(2j * np.pi * f * dt)
    H = np.array([C @ np.linalg.solve(zk * np.eye(len(A)) - A, B) + D for zk in z])   # [f, output, input]
    truth = discretize(rate_to_encoder(cfg), dt)(z)
    for k in range(2):  # each axis its own loop; the other axis's command does not move it
        assert np.median(np.abs(20 * np.log10(np.abs(H[:, k, k] / truth)))) < 1.0
        assert np.median(np.abs(H[:, k, 1 - k]) / np.abs(truth)) < 0.1
