"""``antid serve`` options and service settings (pydantic-settings), in process (no server started)."""
from __future__ import annotations

import argparse
import socket

import pytest

from antid.errors import AntidError
from antid_cli import main
from antid_cli.serve import parse_size
from service.config import DEFAULT_MAX_UPLOAD, Settings, database_url, load_settings
from service.config import parse_size as parse_size_setting


@pytest.mark.parametrize("text, size", [("1048576", 1048576), ("512M", 512 * 10**6), ("2GiB", 2 * 1024**3),
                                        ("1.5k", 1500), ("10kib", 10 * 1024), ("3 b", 3)])
def test_parse_size(text, size):
    assert parse_size(text) == size


@pytest.mark.parametrize("text", ["", "x", "-1", "1ib", "2 GB GB"])
def test_parse_size_refuses(text):
    with pytest.raises(argparse.ArgumentTypeError):
        parse_size(text)
    with pytest.raises(ValueError, match="not a size"):
        parse_size_setting(text)


def test_database_urls(tmp_path):
    assert database_url(None, tmp_path) == f"sqlite:///{tmp_path.resolve() / 'antid.sqlite3'}"
    assert database_url("postgresql://u:p@h:5/d", tmp_path) == "postgresql+psycopg://u:p@h:5/d"
    assert database_url("postgres://u@h/d", tmp_path) == "postgresql+psycopg://u@h/d"
    assert database_url("postgresql+psycopg://u@h/d", tmp_path) == "postgresql+psycopg://u@h/d"
    assert database_url(str(tmp_path / "x.db"), tmp_path) == f"sqlite:///{tmp_path / 'x.db'}"
    with pytest.raises(AntidError, match="mysql"):
        database_url("mysql://u@h/d", tmp_path)


def test_token_file_wins_over_environment(tmp_path, clean_env):
    clean_env.setenv("ANTID_TOKEN", "from-env")
    assert load_settings().token == "from-env"
    (tmp_path / "t").write_text("from-file\n")
    assert load_settings(token_file=str(tmp_path / "t")).token == "from-file"
    clean_env.setenv("ANTID_TOKEN_FILE", str(tmp_path / "t"))
    assert load_settings().token == "from-file"
    clean_env.delenv("ANTID_TOKEN_FILE")
    (tmp_path / "empty").write_text("\n")
    with pytest.raises(AntidError, match="empty"):
        load_settings(token_file=str(tmp_path / "empty"))
    clean_env.delenv("ANTID_TOKEN")
    assert load_settings().token is None
    clean_env.setenv("ANTID_TOKEN", "")   # an empty variable is refused (test_service_auth.py)
    with pytest.raises(AntidError, match="--no-auth"):
        load_settings()


def test_settings_from_the_environment_and_options(tmp_path, clean_env):
    s = load_settings()
    assert (s.store, s.db, s.workers, s.max_upload, s.token, s.shutdown_grace_s) == (
        Settings.model_fields["store"].default, None, 2, DEFAULT_MAX_UPLOAD, None, 10.0)
    clean_env.setenv("ANTID_STORE", str(tmp_path / "st"))
    clean_env.setenv("ANTID_WORKERS", "3")
    clean_env.setenv("ANTID_MAX_UPLOAD", "512M")
    clean_env.setenv("ANTID_SHUTDOWN_GRACE_S", "2.5")
    clean_env.setenv("ANTID_DB", "postgres://u@h/d")
    s = load_settings()
    assert (s.store, s.workers, s.max_upload, s.shutdown_grace_s) == (tmp_path / "st", 3, 512 * 10**6, 2.5)
    assert s.db_url == "postgresql+psycopg://u@h/d"
    s = load_settings(workers=1, max_upload="2GiB", db=None)   # options win; None: not given
    assert (s.workers, s.max_upload, s.db) == (1, 2 * 1024**3, "postgres://u@h/d")
    clean_env.setenv("ANTID_WORKERS", "many")
    with pytest.raises(AntidError, match=r"^--workers many: "):
        load_settings()


@pytest.mark.parametrize("values, message", [
    ({"workers": 0}, "--workers 0: need at least one worker"),
    ({"max_upload": 0}, "--max-upload 0: must be positive"),
    ({"max_upload": "lots"}, "--max-upload lots: not a size"),
    ({"shutdown_grace_s": -1}, "--shutdown-grace -1: must be 0 or more seconds"),
    ({"shutdown_grace_s": float("nan")}, "--shutdown-grace nan: must be 0 or more seconds"),
    ({"db": "mysql://u@h/d"}, "--db mysql://...: only sqlite and postgresql"),
    ({"token": "  "}, "the token (ANTID_TOKEN) is empty"),
    ({"colour": "red"}, "colour"),
])
def test_bad_settings_in_one_line(values, message, clean_env):
    with pytest.raises(AntidError) as exc:
        load_settings(**values)
    assert str(exc.value).startswith(message) and "\n" not in str(exc.value)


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
