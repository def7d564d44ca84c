"""``antid serve`` options and service settings, in process (no server started)."""
from __future__ import annotations

import argparse
import socket

import pytest

from antid.errors import AntidError
from antid_cli import main
from antid_cli.serve import parse_size
from service.config import Settings, database_url


@pytest.mark.parametrize("text, size", [("1048576", 1048576), ("512M", 512 * 10**6), ("2GiB", 2 * 1024**3),
                                        ("1.5k", 1500), ("10kib", 10 * 1024), ("3 b", 3)])
def test_parse_size(text, size):
    assert parse_size(text) == size


@pytest.mark.parametrize("text", ["", "x", "-1", "1ib", "2 GB GB"])
def test_parse_size_refuses(text):
    with pytest.raises(argparse.ArgumentTypeError):
        parse_size(text)


def test_database_urls(tmp_path):
    assert database_url(None, tmp_path) == f"sqlite:///{tmp_path.resolve() / 'antid.sqlite3'}"
    assert database_url("postgresql://u:p@h:5/d", tmp_path) == "postgresql+psycopg://u:p@h:5/d"
    assert database_url("postgres://u@h/d", tmp_path) == "postgresql+psycopg://u@h/d"
    assert database_url("postgresql+psycopg://u@h/d", tmp_path) == "postgresql+psycopg://u@h/d"
    assert database_url(str(tmp_path / "x.db"), tmp_path) == f"sqlite:///{tmp_path / 'x.db'}"
    with pytest.raises(AntidError, match="mysql"):
        database_url("mysql://u@h/d", tmp_path)


def test_token_file_wins_over_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("ANTID_TOKEN", "from-env")
    assert Settings.token_from(None) == "from-env"
    (tmp_path / "t").write_text("from-file\n")
    assert Settings.token_from(str(tmp_path / "t")) == "from-file"
    (tmp_path / "empty").write_text("\n")
    with pytest.raises(AntidError, match="empty"):
        Settings.token_from(str(tmp_path / "empty"))
    monkeypatch.delenv("ANTID_TOKEN")
    assert Settings.token_from(None) is None


def test_serve_reports_bad_options_in_one_line(tmp_path, capsys):
    # port 1 on loopback: nothing listens there, so PostgreSQL refuses at once
    assert main(["serve", "--store", str(tmp_path), "--db", "postgresql://nobody@127.0.0.1:1/none"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --db: cannot open the database") and err.count("\n") == 1
    assert main(["serve", "--store", str(tmp_path), "--workers", "0"]) == 2
    assert "--workers 0" in capsys.readouterr().err
    assert main(["serve", "--store", str(tmp_path), "--token-file", str(tmp_path / "missing")]) == 2
    assert "--token-file" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["serve", "--max-upload", "lots"])
    assert exc.value.code == 2 and "not a size" in capsys.readouterr().err
    assert main(["serve", "--store", str(tmp_path), "--shutdown-grace", "-1"]) == 2
    assert "--shutdown-grace -1" in capsys.readouterr().err
    with socket.create_server(("127.0.0.1", 0)) as busy:
        port = busy.getsockname()[1]
        assert main(["serve", "--store", str(tmp_path), "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: --host 127.0.0.1 --port {port}: cannot listen: Address already in use\n"
    assert main(["serve", "--store", str(tmp_path), "--host", "no-such-host.invalid"]) == 2
    assert capsys.readouterr().err.startswith("error: --host no-such-host.invalid: ")
