"""The page's auth (issue 21), in process: without the token only the login form is served (401),
the session cookie is HttpOnly and SameSite=Strict, and a request with it from another site,
or a write without ``X-Antid-Request``, is refused.

The attacks: another site's page posting to the API with the browser's cookie (form, fetch),
reading it by DNS rebinding, signing the browser in with its own form (login CSRF), an open
redirect through ``next``, a forged or expired cookie.
"""
from __future__ import annotations

import doctest

import pytest
from fastapi.testclient import TestClient

import service.web.session
from service import Settings, create_app
from service.web.router import PAGES, STATIC
from service.web.session import COOKIE, SESSION_TTL_S, make_session

TOKEN = "page-token"
BASE = "http://127.0.0.1:8000"
PAGE_PATHS = [p.replace("{model_id}", "m1").replace("{antenna}", "dss26").replace("{axis}", "azimuth") for p in PAGES]

pytestmark = pytest.mark.timeout(120)


def test_examples_run():
    assert doctest.testmod(service.web.session).failed == 0


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    settings = Settings(store=tmp_path_factory.mktemp("web") / "store", token=TOKEN, workers=1, shutdown_grace_s=0.0)
    with TestClient(create_app(settings), base_url=BASE) as client:
        yield client


def _signed_in(site) -> TestClient:
    site.cookies.clear()
    r = site.post("/login", data={"token": TOKEN, "next": "/logs"}, follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/logs", r.text
    return site


@pytest.mark.parametrize("path", [*PAGE_PATHS, "/static/app.js", "/static/uPlot.iife.min.js", "/v1/antennas",
                                  "/v1/logs", "/v1/models", "/v1/designs", "/v1/compare?a=x&b=y"])
def test_without_the_token_only_the_login_form(site, path):
    site.cookies.clear()
    r = site.get(path)
    assert r.status_code == 401, r.text
    if path.startswith("/v1"):
        assert r.json() == {"detail": "missing or invalid bearer token"}
    else:
        assert 'name="token"' in r.text and "<script" not in r.text and 'src="/static' not in r.text
        assert "frame-ancestors 'none'" in r.headers["content-security-policy"]
    for value in (make_session("not-the-token"), make_session(TOKEN, now=0.0)):   # forged, expired
        site.cookies.set(COOKIE, value)
        assert site.get(path).status_code == 401
    site.cookies.clear()


def test_login_sets_a_strict_httponly_session(site):
    site.cookies.clear()
    r = site.post("/login", data={"token": "wrong", "next": "/"}, follow_redirects=False)
    assert r.status_code == 401 and "not the token of this server" in r.text and "set-cookie" not in r.headers
    r = site.post("/login", data={"token": TOKEN, "next": "/axes/dss26/azimuth"}, follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/axes/dss26/azimuth"
    cookie = r.headers["set-cookie"]
    assert cookie.startswith(f"{COOKIE}=") and TOKEN not in cookie
    attrs = {a.strip().split("=")[0].lower(): a.strip() for a in cookie.split(";")}
    assert "httponly" in attrs and attrs["samesite"].lower() == "samesite=strict" and attrs["path"] == "Path=/"
    assert attrs["max-age"] == f"Max-Age={SESSION_TTL_S}"
    for path in PAGE_PATHS:
        r = site.get(path)
        assert r.status_code == 200 and '<main id="app"' in r.text, path
        assert 'data-auth="token"' in r.text
    js = site.get("/static/app.js")
    assert js.status_code == 200 and js.headers["content-type"].startswith("text/javascript")
    assert site.get("/v1/antennas").status_code == 200
    assert site.get("/static/nope.js").status_code == 404


def test_static_files_are_versioned_and_shipped(site):
    _signed_in(site)
    shell = site.get("/").text
    for name in ("app.js", "app.css", "uPlot.iife.min.js", "uPlot.min.css"):
        version = STATIC[name][2]
        assert f"/static/{name}?v={version}" in shell
        r = site.get(f"/static/{name}?v={version}")
        assert r.status_code == 200 and "immutable" in r.headers["cache-control"]
        assert r.content == STATIC[name][0]
    assert "cdn" not in shell.lower() and "https://" not in shell


def test_cookie_requests_from_another_site_are_refused(site):
    c = _signed_in(site)
    # a write without the page's header: what a form or a simple fetch() of another site could send
    r = c.post("/v1/logs", content=b"x", headers={"content-type": "application/octet-stream"})
    assert r.status_code == 403 and "X-Antid-Request" in r.json()["detail"]
    assert c.delete("/v1/models/nothing").status_code == 403
    assert c.post("/v1/logs/none/identify", json={}, headers={"x-antid-request": "1"}).status_code == 404  # passed
    for headers in ({"origin": "http://evil.example"}, {"origin": "null"}, {"sec-fetch-site": "cross-site"},
                    {"sec-fetch-site": "same-site"}):
        assert c.get("/v1/antennas", headers=headers).status_code == 403, headers
        assert c.post("/v1/logs/none/identify", json={}, headers={"x-antid-request": "1", **headers}).status_code == 403
        r = c.get("/", headers=headers)   # the page itself: the login form, not the app
        assert r.status_code == 401 and 'name="token"' in r.text
    for headers in ({"origin": BASE}, {"sec-fetch-site": "same-origin"}, {"sec-fetch-site": "none"}):
        assert c.get("/v1/antennas", headers=headers).status_code == 200, headers
    # the bearer token still works alone (programs), and a wrong one is not rescued by the cookie
    assert c.get("/v1/antennas", headers={"authorization": f"Bearer {TOKEN}"}).status_code == 200
    assert c.get("/v1/antennas", headers={"authorization": "Bearer wrong"}).status_code == 401


def test_login_and_logout_from_another_site_are_refused(site):
    site.cookies.clear()
    r = site.post("/login", data={"token": TOKEN}, headers={"origin": "http://evil.example"}, follow_redirects=False)
    assert r.status_code == 403 and "set-cookie" not in r.headers
    c = _signed_in(site)
    assert c.post("/logout", headers={"origin": "http://evil.example"}, follow_redirects=False).status_code == 403
    r = c.post("/logout", follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"].startswith("/login")
    assert f"{COOKIE}=" in r.headers["set-cookie"] and "Max-Age=0" in r.headers["set-cookie"]


@pytest.mark.parametrize("target", ["//evil.example/x", "https://evil.example", "/\\evil.example", "javascript:x"])
def test_next_is_never_an_open_redirect(site, target):
    site.cookies.clear()
    r = site.post("/login", data={"token": TOKEN, "next": target}, follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/"
    assert site.get("/login", params={"next": target}, follow_redirects=False).headers["location"] == "/"


def test_a_server_without_a_token_serves_the_page_to_its_own_names(tmp_path):
    settings = Settings(store=tmp_path / "store", workers=1, shutdown_grace_s=0.0)
    with TestClient(create_app(settings), base_url=BASE) as c:
        r = c.get("/")
        assert r.status_code == 200 and 'data-auth="none"' in r.text
        assert c.get("/", headers={"host": "evil.example"}).status_code == 400    # DNS rebinding
        assert c.get("/static/app.js", headers={"host": "evil.example"}).status_code == 400
        assert c.get("/login", follow_redirects=False).status_code == 303
        # the page's own calls pass the token-less server's rules
        assert c.post("/v1/logs/none/identify", json={}, headers={"x-antid-request": "1", "origin": BASE}
                      ).status_code == 404
