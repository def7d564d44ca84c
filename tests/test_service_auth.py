"""Auth and cross-origin defences (issue 20, item 4), in process.

The attacks: ``ANTID_TOKEN=`` (empty) silently disabling auth; a server without a token bound
beyond loopback; a token sent as ``Bearer  <token>`` (two spaces) or with extra parts; a web page
the operator visits posting ``text/plain`` uploads, body-less identify POSTs or multipart forms
to a token-less server on 127.0.0.1 (simple requests: no CORS preflight), and DNS rebinding
(a page's own name resolved to 127.0.0.1, so its requests carry ``Host: evil.example``).
"""
from __future__ import annotations

import pytest
from _service_server import make_log, store_files
from fastapi.testclient import TestClient

from antid.errors import AntidError
from antid_cli import main
from service import Settings, create_app, load_settings

pytestmark = pytest.mark.timeout(300)
BASE = "http://127.0.0.1:8000"


def test_an_empty_token_is_refused_at_start(tmp_path, clean_env, capsys):
    clean_env.setenv("ANTID_TOKEN", "")
    assert main(["serve", "--store", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert err == ("error: the token (ANTID_TOKEN) is empty; give a token, or serve without one explicitly "
                   "with --no-auth\n")
    assert not (tmp_path / "s").exists()   # refused before anything is made
    assert load_settings(no_auth=True).token is None   # explicit: accepted
    clean_env.delenv("ANTID_TOKEN")
    (tmp_path / "empty").write_text(" \n")
    assert main(["serve", "--store", str(tmp_path / "s"), "--token-file", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: --token-file {tmp_path / 'empty'}: the file is empty; ") and err.count("\n") == 1
    assert load_settings(token_file=str(tmp_path / "empty"), no_auth=True).token is None
    clean_env.setenv("ANTID_TOKEN", "s3cret")
    with pytest.raises(AntidError, match="^--no-auth: but a token is given too"):
        load_settings(no_auth=True)
    for bad in ("two words", "tab\there", "ünïcode"):
        clean_env.setenv("ANTID_TOKEN", bad)
        with pytest.raises(AntidError, match="printable ASCII without spaces"):
            load_settings()
    clean_env.delenv("ANTID_TOKEN")
    assert load_settings().token is None   # unset: no auth, loopback only (below)


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.0.2.1", "example.org"])
def test_no_token_binds_loopback_only(tmp_path, clean_env, capsys, host):
    for extra in ([], ["--no-auth"]):
        assert main(["serve", "--store", str(tmp_path / "s"), "--host", host, *extra]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: --host {host}: a server without a token binds only loopback") \
            and err.count("\n") == 1, err
    assert not (tmp_path / "s").exists()


@pytest.fixture(scope="module")
def open_api(tmp_path_factory):
    """A server without a token, as ``antid serve`` on 127.0.0.1 makes it."""
    settings = Settings(store=tmp_path_factory.mktemp("open") / "store", workers=1, shutdown_grace_s=0.0)
    with TestClient(create_app(settings, host="127.0.0.1"), base_url=BASE) as client:
        client.settings = settings
        yield client


@pytest.fixture(scope="module")
def log_bytes(tmp_path_factory) -> bytes:
    return make_log(tmp_path_factory.mktemp("authlog") / "a.mcap", seed=21).read_bytes()


def test_cross_origin_simple_requests_are_refused(open_api, log_bytes):
    c = open_api
    before = store_files(c.settings.store)
    # what a form or fetch() without preflight can send: text/plain, urlencoded, multipart, no body
    for r in (c.post("/v1/logs", content=log_bytes, headers={"content-type": "text/plain"}),
              c.post("/v1/logs", content=log_bytes, headers={"content-type": "application/x-www-form-urlencoded"}),
              c.post("/v1/logs", files={"file": ("a.mcap", log_bytes)}),
              c.post("/v1/logs", content=log_bytes)):
        assert r.status_code == 415 and "X-Antid-Request" in r.json()["detail"], r.text
    assert store_files(c.settings.store) == before and c.get("/v1/logs").json() == []
    log_id = c.post("/v1/logs", content=log_bytes, headers={"content-type": "application/octet-stream"}).json()["id"]
    assert c.post("/v1/logs", files={"file": ("a.mcap", log_bytes)},
                  headers={"x-antid-request": "1"}).json()["id"] == log_id
    r = c.post(f"/v1/logs/{log_id}/identify")   # body-less: a simple request
    assert r.status_code == 415, r.text
    r = c.post(f"/v1/logs/{log_id}/identify", content=b'{"order": 1}', headers={"content-type": "text/plain"})
    assert r.status_code == 415, r.text
    # another origin's page, even with a JSON body (its preflight fails; a non-browser may not care)
    r = c.post(f"/v1/logs/{log_id}/identify", json={}, headers={"origin": "http://evil.example"})
    assert r.status_code == 403 and "Origin" in r.json()["detail"], r.text
    r = c.get("/v1/logs", headers={"origin": "null"})
    assert r.status_code == 403, r.text
    r = c.post(f"/v1/logs/{log_id}/identify", json={}, headers={"origin": BASE})   # this server's own page
    assert r.status_code == 202, r.text
    assert c.post(f"/v1/logs/{log_id}/identify", headers={"x-antid-request": "1"}).status_code == 202


@pytest.mark.parametrize("host, code", [("evil.example", 400), ("evil.example:8000", 400), ("127.0.0.1.nip.io", 400),
                                        ("", 400), ("127.0.0.1:8000", 200), ("localhost:8000", 200),
                                        ("LOCALHOST", 200), ("[::1]:8000", 200)])
def test_dns_rebinding_is_refused(open_api, host, code):
    r = open_api.get("/v1/logs", headers={"host": host})
    assert r.status_code == code, r.text
    if code == 400:
        assert "not a name of this server" in r.json()["detail"]
    assert open_api.get("/healthz", headers={"host": host}).status_code == 200   # liveness only, no data


def test_the_bound_address_is_a_name_of_the_server(tmp_path):
    settings = Settings(store=tmp_path / "store", workers=1, shutdown_grace_s=0.0)
    with TestClient(create_app(settings, host="127.0.0.2"), base_url="http://127.0.0.2:9000") as c:
        assert c.get("/v1/logs").status_code == 200
        assert c.get("/v1/logs", headers={"host": "evil.example"}).status_code == 400


def test_authorization_header_is_parsed_strictly(api):
    from _service_server import TOKEN

    for header in (f"Bearer  {TOKEN}", f"Bearer {TOKEN} extra", f"Bearer\t{TOKEN}", f"Bearer{TOKEN}",
                   f"Bearer {TOKEN},Bearer {TOKEN}", f"Basic {TOKEN}", f" Bearer {TOKEN}", "Bearer", ""):
        r = TestClient(api.app).get("/v1/logs", headers={"authorization": header})
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer", (header, r.text)
    for header in (f"Bearer {TOKEN}", f"bearer {TOKEN}"):   # the scheme is case-insensitive (RFC 9110)
        assert TestClient(api.app).get("/v1/logs", headers={"authorization": header}).status_code == 200
    # with a token, the cross-origin checks are the token's: multipart works without the header
    assert api.post("/v1/logs", files={"file": ("x", b"")}).status_code == 422


def test_openapi_documents_the_auth_errors(open_api):
    doc = open_api.get("/openapi.json").json()
    for path, method in (("/v1/logs", "post"), ("/v1/logs/{log_id}", "get"), ("/v1/models/{model_id}", "get")):
        responses = doc["paths"][path][method]["responses"]
        for code in ("400", "401", "403", "415"):
            assert responses[code]["content"]["application/json"]["schema"] == {"$ref": "#/components/schemas/ErrorOut"}
    params = {p["name"] for p in doc["paths"]["/v1/logs"]["post"].get("parameters", [])}
    assert "x-antid-request" in params


def test_the_openapi_document_and_docs_need_the_token(api):
    # with a token, the API's own description is the token holder's too (issue 21: every route 401)
    bare = TestClient(api.app)
    for path in ("/openapi.json", "/docs"):
        assert bare.get(path).status_code == 401, path
        assert api.get(path).status_code == 200, path


def test_the_token_is_checked_before_routing_and_before_any_body(api):
    # the gate stands in front of the routes (service.middleware.TokenGate): without the token a
    # path under /v1 that names no route, or a body over the JSON limit, is a 401 like any other,
    # saying nothing of what exists or is accepted; with it, 404 and 413 as before
    from _service_server import TOKEN

    from service.middleware import MAX_JSON_BODY
    bare = TestClient(api.app)
    big = b"{" + b" " * (MAX_JSON_BODY + 10) + b"}"
    for r in (bare.get("/v1/nosuch"), bare.get("/v1"),
              bare.post("/v1/identify", content=big, headers={"content-type": "application/json"})):
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer", r.text
        assert r.json() == {"detail": "missing or invalid bearer token"}
    assert api.get("/v1/nosuch").status_code == 404
    assert api.post("/v1/identify", content=big, headers={"content-type": "application/json"}).status_code == 413
    assert bare.get("/healthz").status_code == 200        # outside /v1: no token needed
    # behind a proxy's prefix (ASGI root_path) the same routes are gated the same
    proxied = TestClient(api.app, root_path="/antid")
    assert proxied.get("/antid/v1/logs").status_code == 401
    assert proxied.get("/antid/v1/logs", headers={"authorization": f"Bearer {TOKEN}"}).status_code == 200


def test_a_kept_plot_is_answered_before_routing_behind_the_token(api, monkeypatch):
    # service.middleware.KeptPlots answers a plot the cache holds, inside the gate; any query the
    # route would read otherwise goes to the route (which validates it)
    plots = api.app.state.services.plots
    png = b"\x89PNG kept"
    plots.cache.put(("m1", "bode", None, None, 500), png)
    plots.cache.put(("m1", "bode", 10.0, None, 120), png)

    async def routed(*_args, **_kw):
        return b"routed"

    monkeypatch.setattr(plots, "bode", routed)
    assert TestClient(api.app).get("/v1/models/m1/bode.png").status_code == 401
    for query in ("", "?n=500", "?fmin=10&n=120", "?n=120&fmin=1e1", "?fmin=10.0&n=0120"):
        r = api.get(f"/v1/models/m1/bode.png{query}")
        assert r.status_code == 200 and r.content == png, query
        assert r.headers["content-type"] == "image/png" and r.headers["content-length"] == str(len(png))
    for query in ("?n=500&n=500", "?n=500&x=1", "?fmin=20", "?fmax=10&fmin=10&n=120"):
        assert api.get(f"/v1/models/m1/bode.png{query}").content == b"routed", query
    for query in ("?n=1", "?n=5001", "?fmin=-1", "?fmin=abc", "?n=1e3"):
        assert api.get(f"/v1/models/m1/bode.png{query}").status_code == 422, query
    assert TestClient(api.app, root_path="/antid").get(
        "/antid/v1/models/m1/bode.png", headers={"authorization": api.headers["authorization"]}).content == png
