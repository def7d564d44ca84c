"""``antid inspect`` and ``antid import`` through ``antid_cli.main``."""
from __future__ import annotations

import json

import numpy as np
import pytest

from antid_cli import main
from fieldlogs import write_log

T0 = 1_700_000_000_000_000_000


@pytest.fixture
def log(tmp_path):
    path = tmp_path / "dss26.mcap"
    y = np.cumsum(np.random.default_rng(0).standard_normal(2000))
    y[500:510] = np.nan
    write_log(path, {"/az/rate_cmd": (T0, 5_000_000, np.sin(np.arange(2000.0))), "/az/encoder": (T0, 5_000_000, y)},
              {"antenna": "DSS-26", "axis": "azimuth", "sample_rate_hz": "200", "input": "/az/rate_cmd",
               "output": "/az/encoder"}, block=64)
    return path


def test_inspect_table(log, capsys):
    assert main(["inspect", str(log)]) == 0
    out = capsys.readouterr().out
    assert "antenna=DSS-26" in out and "duration 9.995 s" in out and "summary yes" in out
    rows = [line.split() for line in out.splitlines() if line.startswith("  /az/")]
    assert ["/az/encoder", "json", "antid.SampleBlock", "32"] in rows  # channel table
    assert ["/az/encoder", "2000", "200", "0", "0", "10"] in rows      # signal table: samples, rate, gaps, NaN
    assert "/az/encoder: 10 NaN/inf samples from t=2.5 s to t=2.545 s" in out


def test_inspect_json(log, capsys):
    assert main(["inspect", str(log), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["metadata"]["axis"] == "azimuth" and info["duration_s"] == pytest.approx(9.995)
    assert {c["topic"]: c["message_count"] for c in info["channels"]} == {"/az/rate_cmd": 32, "/az/encoder": 32}
    sig = {s["selector"]: s for s in info["signals"]}
    assert sig["/az/encoder"]["nonfinite"] == 10 and sig["/az/encoder"]["rate_hz"] == 200
    assert sig["/az/rate_cmd"]["samples"] == 2000 and sig["/az/rate_cmd"]["start_ns"] == T0


@pytest.mark.parametrize("content, words", [(b"", "empty file"), (b"hello world", "not an MCAP file"),
                                            (None, "truncated")])
def test_inspect_bad_files_exit_2_one_line(tmp_path, log, capsys, content, words):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(log.read_bytes()[:700] if content is None else content)
    assert main(["inspect", str(bad)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    (line,) = captured.err.splitlines()
    assert line.startswith(f"error: {bad}: ") and words in line


def test_import_csv_then_inspect(tmp_path, capsys):
    rng = np.random.default_rng(1)
    u, y = rng.standard_normal((2, 300))
    src = tmp_path / "bench.csv"
    src.write_text("cmd,enc\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(u.tolist(), y.tolist())))
    out = tmp_path / "bench.mcap"
    assert main(["import", str(src), "--rate", "250", "--input", "cmd", "--output", "enc", "--meta", "antenna=lab",
                 "--meta", "unit:/enc=mdeg", "-o", str(out)]) == 0
    assert "2 signals" in capsys.readouterr().out
    assert main(["inspect", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["metadata"] == {"input": "/cmd", "output": "/enc", "sample_rate_hz": "250", "antenna": "lab",
                                "unit:/enc": "mdeg"}
    assert [(s["selector"], s["samples"], s["rate_hz"]) for s in info["signals"]] == [("/cmd", 300, 250),
                                                                                      ("/enc", 300, 250)]


def test_import_daisy_with_columns(tmp_path, realdata_dir, capsys):
    out = tmp_path / "arm.mcap"
    assert main(["import", str(realdata_dir / "daisy-robot-arm/robot_arm.dat"), "--rate", "100", "--columns", "u,y",
                 "--input", "u", "--output", "y", "-o", str(out)]) == 0
    assert "1024 samples at 100 Hz" in capsys.readouterr().out


@pytest.mark.parametrize("extra, words", [(["--input", "nope"], "no column 'nope'; columns: cmd, enc"),
                                          (["--meta", "novalue"], "--meta wants key=value"),
                                          (["--rate", "-5"], "--rate must be a positive")])
def test_import_errors_exit_2_one_line(tmp_path, capsys, extra, words):
    src = tmp_path / "x.csv"
    src.write_text("cmd,enc\n1,2\n2,3\n3,5\n")
    args = {"--rate": "10", "--input": "cmd", "--output": "enc"}
    for k in range(0, len(extra), 2):
        args[extra[k]] = extra[k + 1]
    argv = ["import", str(src), "-o", str(tmp_path / "x.mcap")] + [a for kv in args.items() for a in kv]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("error: ") and words in line


def test_import_takes_the_file_s_rate_and_refuses_a_contradicting_one(tmp_path, capsys, realdata_dir):
    src = realdata_dir / "twomass-motorbench" / "MultisineTypeA.mat"
    base = ["import", str(src), "--input", "iq_adx", "--output", "theta_mx", "-o"]
    assert main(base + [str(tmp_path / "a.mcap")]) == 0
    assert "at 2500 Hz" in capsys.readouterr().out
    assert main(base + [str(tmp_path / "b.mcap"), "--rate", "1000"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert "contradicts the file's own 2500 Hz (variable fs)" in line and "--force-rate" in line
    assert main(base + [str(tmp_path / "c.mcap"), "--rate", "1000", "--force-rate"]) == 0
    assert "at 1000 Hz" in capsys.readouterr().out


def test_import_several_inputs_and_matrix_columns(tmp_path, capsys):
    import scipy.io
    rng = np.random.default_rng(2)
    u, y = rng.standard_normal((400, 2)), rng.standard_normal((2, 400))
    src = tmp_path / "mimo.mat"
    scipy.io.savemat(src, {"u": u, "y": y, "fs": 200.0, "opts": {"order": 4}, "ref": np.arange(40.0)})
    out = tmp_path / "mimo.mcap"
    assert main(["import", str(src), "--input", "u[0]", "--input", "u[1]", "--output", "y[0], y[1]",
                 "-o", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert "4 signals" in printed[0] and "input /u[0], /u[1], output /y[0], /y[1]" in printed[0]
    assert printed[1].startswith("not imported: ")
    assert "opts (a struct)" in printed[1] and "ref (40 samples" in printed[1]
    assert main(["inspect", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["metadata"]["input"] == "/u[0],/u[1]" and info["metadata"]["output"] == "/y[0],/y[1]"
    assert [s["selector"] for s in info["signals"]] == ["/u[0]", "/u[1]", "/y[0]", "/y[1]"]


@pytest.mark.parametrize("flags, words", [
    (["--input", "cmd,,enc2"], "--input 'cmd,,enc2' has an empty item"),
    (["--input", "cmd", "--input", "cmd"], "--input cmd named twice"),
    (["--input", "cmd", "--input", "enc"], "--input and --output are the same signal enc"),
    (["--input", "cmd,nope"], "no column 'nope'; columns: cmd, enc"),
])
def test_import_bad_selector_lists_exit_2_one_line(tmp_path, capsys, flags, words):
    src = tmp_path / "x.csv"
    src.write_text("cmd,enc\n1,2\n2,3\n3,5\n")
    argv = ["import", str(src), "--rate", "10", "--output", "enc", *flags, "-o", str(tmp_path / "x.mcap")]
    assert main(argv) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("error: ") and words in line
