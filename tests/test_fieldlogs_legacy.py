"""Legacy import: the real data sets and CSV / text tables round-trip exactly."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from fieldlogs import FieldLogError, import_legacy, inspect_log, load_table, read_signals


@pytest.mark.parametrize("rel, rate, inp, out", [
    ("twomass-motorbench/MultisineTypeA.mat", 2500, "iq_adx", "theta_mx"),
    ("emps/DATA_EMPS.mat", 1000, "vir", "qm"),
])
def test_real_mat_sets_import_exactly(tmp_path, realdata_dir, rel, rate, inp, out):
    src = realdata_dir / rel
    log = tmp_path / "log.mcap"
    import_legacy(src, log, rate_hz=rate, input=inp, output=out, metadata={"antenna": "bench"})
    truth = scipy.io.loadmat(src)
    rec = read_signals(log, [f"/{inp}", f"/{out}"])
    assert rec.rate_hz == rate and rec.segments == [(0, truth[inp].size)] and rec.issues == []
    np.testing.assert_array_equal(rec.signals[f"/{inp}"], truth[inp].ravel())
    np.testing.assert_array_equal(rec.signals[f"/{out}"], truth[out].ravel())
    assert rec.metadata["input"] == f"/{inp}" and rec.metadata["output"] == f"/{out}"
    assert float(rec.metadata["sample_rate_hz"]) == rate and rec.metadata["antenna"] == "bench"
    info = inspect_log(log)
    assert info.issues == [] and all(s.rate_hz == pytest.approx(rate) for s in info.signals)
    assert {s.selector for s in info.signals} >= {f"/{inp}", f"/{out}"}


def test_emps_scalars_go_to_metadata(tmp_path, realdata_dir):
    log = tmp_path / "emps.mcap"
    written = import_legacy(realdata_dir / "emps/DATA_EMPS.mat", log, rate_hz=1000, input="vir", output="qm",
                            signals=["qg"])
    assert list(written) == ["vir", "qm", "qg"]
    meta = read_signals(log, ["/vir"]).metadata
    assert float(meta["mat:gtau"]) == float(scipy.io.loadmat(realdata_dir / "emps/DATA_EMPS.mat")["gtau"][0, 0])
    assert {c.topic for c in inspect_log(log).channels} == {"/vir", "/qm", "/qg"}


def test_daisy_headerless_table_with_columns(tmp_path, realdata_dir):
    src = realdata_dir / "daisy-robot-arm/robot_arm.dat"
    log = tmp_path / "arm.mcap"
    import_legacy(src, log, rate_hz=100, input="u", output="y", columns=["u", "y"])
    truth = np.loadtxt(src)
    rec = read_signals(log, ["/u", "/y"])
    np.testing.assert_array_equal(rec.signals["/u"], truth[:, 0])
    np.testing.assert_array_equal(rec.signals["/y"], truth[:, 1])
    with pytest.raises(FieldLogError, match=r"robot_arm\.dat: the first line holds numbers, not column names"):
        import_legacy(src, log, rate_hz=100, input="u", output="y")


@pytest.mark.parametrize("sep", [",", ";", " \t "])
def test_csv_with_header_round_trips(tmp_path, sep):
    rng = np.random.default_rng(0)
    u, y, w = rng.standard_normal((3, 500)) * [[1], [1e-7], [1e9]]
    src = tmp_path / "test.csv"
    src.write_text(sep.join(["u_cmd", "y_enc", "wind"]) + "\n"
                   + "".join(sep.join(repr(float(x)) for x in row) + "\n" for row in zip(u, y, w)))
    log = tmp_path / "t.mcap"
    import_legacy(src, log, rate_hz=200, input="u_cmd", output="y_enc", metadata={"axis": "elevation"})
    rec = read_signals(log, ["/u_cmd", "/y_enc", "/wind"])
    for name, truth in (("/u_cmd", u), ("/y_enc", y), ("/wind", w)):
        np.testing.assert_array_equal(rec.signals[name], truth)
    assert rec.metadata == {"input": "/u_cmd", "output": "/y_enc", "sample_rate_hz": "200", "axis": "elevation"}


def test_bad_legacy_inputs(tmp_path):
    src = tmp_path / "a.csv"
    src.write_text("u,y\n1,2\n3,4\n5,7\n")
    with pytest.raises(FieldLogError, match=r"a\.csv: no column 'x'; columns: u, y"):
        import_legacy(src, tmp_path / "o.mcap", rate_hz=10, input="x", output="y")
    with pytest.raises(FieldLogError, match="--rate must be a positive"):
        import_legacy(src, tmp_path / "o.mcap", rate_hz=0, input="u", output="y")
    with pytest.raises(FieldLogError, match=r"not a numeric table \(with --columns the file has no header line\)"):
        load_table(src, ["u", "y"])
    plain = tmp_path / "plain.txt"
    plain.write_text("1 2\n3 4\n")
    with pytest.raises(FieldLogError, match=r"2 columns but 3 names \(a, b, c\)"):
        load_table(plain, ["a", "b", "c"])
    bad = tmp_path / "b.csv"
    bad.write_text("u in V,y:enc\n1,2\n3,4\n")
    with pytest.raises(FieldLogError, match=r"column name 'u in V' cannot be a topic"):
        import_legacy(bad, tmp_path / "o.mcap", rate_hz=10, input="u in V", output="y:enc")
    with pytest.raises(FieldLogError, match="no such file"):
        load_table(tmp_path / "missing.csv")
    fake = tmp_path / "v73.mat"  # the header MATLAB writes for an HDF5-based v7.3 file
    fake.write_bytes(b"MATLAB 7.3 MAT-file, Platform: GLNXA64".ljust(116) + b"\0" * 8 + b"\x00\x02IM" + b"\0" * 512)
    with pytest.raises(FieldLogError, match=r"v73\.mat: MATLAB v7\.3"):
        load_table(fake)
    junk = tmp_path / "junk.mat"
    junk.write_bytes(b"\x00\x01garbage" * 10)
    with pytest.raises(FieldLogError, match=r"junk\.mat: not a readable MATLAB"):
        load_table(junk)


@pytest.mark.parametrize("rel, rate, where", [
    ("twomass-motorbench/MultisineTypeA.mat", 2500, "variable fs"),
    ("emps/DATA_EMPS.mat", 1000, "time column t"),
])
def test_the_file_s_own_rate_is_used_and_a_contradicting_rate_refused(tmp_path, realdata_dir, rel, rate, where):
    # the file states its rate (the bench's fs, EMPS's time column): --rate may be left out, a
    # --rate that contradicts it is refused naming both, and --force-rate writes it all the same
    src = realdata_dir / rel
    cols = scipy.io.loadmat(src)
    inp, out = ("iq_adx", "theta_mx") if "twomass" in rel else ("vir", "qm")
    if "t" in cols:                                     # the independent reading of EMPS's rate
        assert 1 / np.median(np.diff(cols["t"].ravel())) == pytest.approx(rate, rel=1e-4)
    import_legacy(src, tmp_path / "own.mcap", rate_hz=None, input=inp, output=out)
    assert read_signals(tmp_path / "own.mcap", [f"/{inp}"]).rate_hz == pytest.approx(rate, rel=1e-4)
    with pytest.raises(FieldLogError, match=rf"--rate {2 * rate:g} Hz contradicts the file's own {rate:g}[.\d]* Hz "
                                            rf"\({where}\)"):
        import_legacy(src, tmp_path / "bad.mcap", rate_hz=2 * rate, input=inp, output=out)
    assert not (tmp_path / "bad.mcap").exists()
    import_legacy(src, tmp_path / "forced.mcap", rate_hz=2 * rate, input=inp, output=out, force_rate=True)
    assert read_signals(tmp_path / "forced.mcap", [f"/{inp}"]).rate_hz == pytest.approx(2 * rate)


def test_a_file_without_a_rate_needs_one(tmp_path):
    src = tmp_path / "t.csv"
    src.write_text("u,y\n" + "".join(f"{k},{2 * k}\n" for k in range(10)))
    with pytest.raises(FieldLogError, match="states no sample rate.*give --rate"):
        import_legacy(src, tmp_path / "o.mcap", rate_hz=None, input="u", output="y")


# --- matrix variables, several inputs and outputs ------------------------------------------------

@pytest.fixture
def matrices(tmp_path):
    """A v5 .mat file: u N x 2 (a column per signal), y 3 x N (a row per signal), what else MATLAB
    users save beside them, and the arrays it holds."""
    rng = np.random.default_rng(4)
    n = 500
    data = {"u": rng.standard_normal((n, 2)), "y": rng.standard_normal((3, n)), "w": rng.standard_normal((n, 1)),
            "fs": 100.0, "gain": np.eye(3), "cube": np.zeros((2, 3, 4)), "opts": {"order": 4}, "label": "run 7",
            "cells": np.array([[1.0, "a"]], dtype=object), "ref": np.arange(50.0),
            "wide": rng.standard_normal((10, 20)), "fft": np.fft.fft(rng.standard_normal(n)), "none": np.zeros((0, 3))}
    src = tmp_path / "bench.mat"
    scipy.io.savemat(src, data)
    return src, data


def test_matrix_columns_become_indexed_signals_named_as_inputs(matrices, tmp_path):
    src, data = matrices
    log = tmp_path / "m.mcap"
    written = import_legacy(src, log, rate_hz=None, input="u[0], u[1]", output=["y[2]", "y[0]"])
    u, y = data["u"], data["y"]
    assert list(written)[:4] == ["u[0]", "u[1]", "y[2]", "y[0]"] and "y[1]" in written and "w" in written
    sels = ["/u[0]", "/u[1]", "/y[0]", "/y[1]", "/y[2]", "/w"]
    rec = read_signals(log, sels)
    for sel, truth in zip(sels, [u[:, 0], u[:, 1], y[0], y[1], y[2], data["w"].ravel()]):
        np.testing.assert_array_equal(rec.signals[sel], truth)
    assert rec.rate_hz == 100.0 and rec.metadata["input"] == "/u[0],/u[1]" and rec.metadata["output"] == "/y[2],/y[0]"


def test_variables_that_are_not_signals_are_listed_with_the_reason(matrices, tmp_path):
    src, _ = matrices
    log = tmp_path / "m.mcap"
    import_legacy(src, log, rate_hz=None, input="u[0]", output="y[0]")
    meta = read_signals(log, ["/u[0]"]).metadata
    skipped = {k.removeprefix("skipped:"): v for k, v in meta.items() if k.startswith("skipped:")}
    assert set(skipped) == {"gain", "cube", "opts", "label", "cells", "ref", "wide", "fft", "none"}
    for name, words in (("gain", "square 3 x 3 matrix"), ("cube", "2 x 3 x 4 array"), ("opts", "struct"),
                        ("label", "text"), ("cells", "cell array"), ("fft", "complex"), ("none", "empty"),
                        ("ref", "50 samples, the input 'u[0]' has 500"), ("wide", "20 samples")):
        assert words in skipped[name], (name, skipped[name])
    assert "longer axis" in skipped["wide"]
    assert {c.topic for c in inspect_log(log).channels} == {"/u[0]", "/u[1]", "/y[0]", "/y[1]", "/y[2]", "/w"}


@pytest.mark.parametrize("kw, words", [
    ({"output": "gain"}, r"variable 'gain' cannot be imported: a square 3 x 3 matrix"),
    ({"output": "cube"}, r"variable 'cube' cannot be imported: a 2 x 3 x 4 array"),
    ({"signals": ["opts"]}, r"variable 'opts' cannot be imported: a struct"),
    ({"signals": ["label"]}, r"variable 'label' cannot be imported: text"),
    ({"signals": ["cells"]}, r"variable 'cells' cannot be imported: a cell array"),
    ({"output": "fft"}, r"variable 'fft' cannot be imported: complex"),
    ({"output": "fs"}, r"variable 'fs' is a scalar \(written as metadata mat:fs\)"),
    ({"output": "y"}, r"variable 'y' is a matrix of 3 signals: name its columns y\[0\] to y\[2\]"),
    ({"output": "y[3]"}, r"no column 'y\[3\]'; columns: u\[0\], u\[1\], y\[0\]"),
    ({"output": "ref"}, r"column 'ref' has 50 samples, 'u\[0\]' has 500: the signals of one log share one length"),
    # 10 x 20 read along its longer axis: 10 signals of 20 samples, refused, not imported as 20 of 10
    ({"signals": ["wide[0]"]}, r"column 'wide\[0\]' has 20 samples, 'u\[0\]' has 500"),
    ({"output": "u[0]"}, r"input and output are the same signal u\[0\]"),
    ({"output": "y[0],y[0]"}, r"output y\[0\] named twice"),
    ({"output": "y[0],"}, r"output 'y\[0\],' has an empty item"),
])
def test_a_variable_asked_for_that_cannot_be_imported_is_an_error_naming_it(matrices, tmp_path, kw, words):
    src, _ = matrices
    args = {"input": "u[0]", "output": "y[0]", **kw}
    with pytest.raises(FieldLogError, match=r"^" + str(src).replace(".", r"\.") + ": " + words):
        import_legacy(src, tmp_path / "o.mcap", rate_hz=None, **args)
    assert not (tmp_path / "o.mcap").exists()


def test_inputs_of_different_lengths_are_refused(tmp_path):
    src = tmp_path / "two.mat"
    scipy.io.savemat(src, {"u1": np.ones(500), "u2": np.ones(499), "y": np.ones(500)})
    with pytest.raises(FieldLogError, match=r"two\.mat: column 'u2' has 499 samples, 'u1' has 500: .*length and rate"):
        import_legacy(src, tmp_path / "o.mcap", rate_hz=10, input=["u1", "u2"], output="y")


def test_the_bench_s_vectors_import_as_before_and_the_rest_is_listed(tmp_path, realdata_dir):
    src = realdata_dir / "twomass-motorbench/MultisineTypeA.mat"
    log = tmp_path / "tm.mcap"
    written = import_legacy(src, log, rate_hz=None, input="iq_adx", output="theta_mx")
    truth = {k: v for k, v in scipy.io.loadmat(src).items() if not k.startswith("__")}
    numeric = {k: v for k, v in truth.items() if type(v) is np.ndarray and v.dtype.kind in "biuf"}
    vectors = [k for k, v in numeric.items() if v.shape == (50000, 1)]
    scalars = [k for k, v in numeric.items() if v.size == 1]
    assert sorted(written) == sorted(vectors)
    for name in vectors:
        np.testing.assert_array_equal(written[name], truth[name].ravel())
    meta = read_signals(log, ["/iq_adx"]).metadata
    skipped = {k.removeprefix("skipped:") for k in meta if k.startswith("skipped:")}
    assert skipped == set(truth) - set(vectors) - set(scalars)      # None, ans, ctp, itp, ms, stp, ref, xf
    assert {k.removeprefix("mat:") for k in meta if k.startswith("mat:")} == set(scalars)


def test_csv_columns_as_several_inputs_and_outputs(tmp_path):
    rng = np.random.default_rng(5)
    table = rng.standard_normal((300, 4))
    src = tmp_path / "mimo.csv"
    src.write_text("u_az,u_el,y_az,y_el\n" + "".join(",".join(map(repr, row.tolist())) + "\n" for row in table))
    log = tmp_path / "mimo.mcap"
    import_legacy(src, log, rate_hz=50, input=["u_az", "u_el"], output="y_az,y_el")
    sels = ["/u_az", "/u_el", "/y_az", "/y_el"]
    rec = read_signals(log, sels)
    for k, sel in enumerate(sels):
        np.testing.assert_array_equal(rec.signals[sel], table[:, k])
    assert rec.metadata == {"input": "/u_az,/u_el", "output": "/y_az,/y_el", "sample_rate_hz": "50"}
