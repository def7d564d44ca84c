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
