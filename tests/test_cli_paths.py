"""Output paths are checked before the work (antid_cli.paths): nothing is overwritten that
should not be, and nothing is left half-done."""
from __future__ import annotations

import json
import os

from antid_cli import main


def _err(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    return err


def test_output_naming_the_input_log_is_refused_and_the_log_kept(tmp_path, capsys):
    log = tmp_path / "test.mcap"
    log.write_bytes(b"\x89MCAP0\r\n not really")
    os.symlink(log, tmp_path / "alias.mcap")
    for out in (log, tmp_path / "alias.mcap", tmp_path / "." / "test.mcap"):
        assert main(["identify", str(log), "-o", str(out)]) == 2
        assert "would overwrite the input" in _err(capsys)
    assert log.read_bytes() == b"\x89MCAP0\r\n not really"


def test_a_plot_path_that_cannot_be_written_stops_before_the_model_is(tmp_path, capsys):
    log, model = tmp_path / "test.mcap", tmp_path / "m.json"
    log.write_bytes(b"")
    assert main(["identify", str(log), "-o", str(model), "--plot-stabilisation", str(tmp_path / "no" / "s.png")]) == 2
    assert "directory" in (err := _err(capsys)) and "does not exist" in err
    assert not model.exists()
    both = tmp_path / "both.png"
    assert main(["identify", str(log), "-o", str(both), "--plot-stabilisation", str(both)]) == 2
    assert "named for two outputs" in _err(capsys)
    assert main(["identify", str(log), "-o", str(model), "--plot-stabilisation", str(tmp_path / "s.xyz")]) == 2
    assert "cannot write plots as .xyz" in _err(capsys)
    assert not model.exists()


def test_directories_and_devices_are_not_replaced(tmp_path, capsys):
    assert main(["model", "dsn34", "-o", str(tmp_path)]) == 2
    assert "not a regular file" in _err(capsys)
    assert tmp_path.is_dir()
    if os.path.exists("/dev/null"):
        assert main(["simulate", "dsn34", "-o", "/dev/null", "--duration", "5"]) == 2
        assert "not a regular file" in _err(capsys)
        assert not os.path.isfile("/dev/null")


def test_a_symlinked_output_keeps_its_link(tmp_path, capsys):
    target, link = tmp_path / "target.json", tmp_path / "link.json"
    os.symlink(target, link)
    assert main(["model", "dsn34", "-o", str(link)]) == 0
    capsys.readouterr()
    assert link.is_symlink() and json.loads(target.read_text())["schema"] == "antid.model/2"
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []


def test_a_built_in_antenna_name_is_no_input_file(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["model", "dsn34", "-o", "dsn34"]) == 0
    capsys.readouterr()
    assert json.loads((tmp_path / "dsn34").read_text())["schema"] == "antid.model/2"


def test_a_model_file_that_is_not_text_is_bad_input(tmp_path, capsys):
    model = tmp_path / "bin.json"
    model.write_bytes(b"\xff\xfe\x00binary")
    log = tmp_path / "l.mcap"
    log.write_bytes(b"")
    assert main(["validate", str(log), str(model)]) == 2
    assert "not UTF-8" in _err(capsys)
