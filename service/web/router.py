"""The observatory's page at ``/``: the fleet, an axis's trend, a model, logs and jobs, a comparison.

Every page is one shell (``static/index.html``) whose script (``static/app.js``) draws it from
the JSON API (``/v1``), which stays the contract; charts are uPlot (MIT, vendored in
``static/``), so nothing is fetched from elsewhere and the page works offline. Paths:

| path | page |
| --- | --- |
| ``/`` | the fleet: every antenna axis, its latest model, flagged changes (filterable) |
| ``/axes/{antenna}/{axis}`` | the axis's trend: each parameter over test time |
| ``/models/{id}`` | a model: Bode (with the analytical model and the measured FRF), modes, drive, validation |
| ``/logs`` | upload (drag and drop), the log's summary, identification, the job's progress |
| ``/compare?a=ID&b=ID`` | two models of an axis (or a model and ``design:NAME``) side by side |

Auth (``service.web.session``): with a token, a page or static file asked for without a valid
session (or bearer token) is answered 401 with the login form, which needs no script or style
from the server; ``POST /login`` takes the token and sets the session cookie; ``POST /logout``
clears it. Without a token (a loopback-only server), the pages are served to requests that name
the server in ``Host`` (DNS rebinding), as the API's checks require.
"""
from __future__ import annotations

import hashlib
import hmac
import html
from importlib import resources
from typing import Annotated
from urllib.parse import quote

from fastapi import APIRouter, Form, HTTPException, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from ..api.deps import _BEARER, _check_unauthenticated  # the API's own rules, for the pages
from .session import COOKIE, SESSION_TTL_S, make_session, same_origin, valid_session

__all__ = ["PAGES", "STATIC", "router"]

router = APIRouter(include_in_schema=False)

STATIC_TYPES = {".js": "text/javascript; charset=utf-8", ".css": "text/css; charset=utf-8",
                ".html": "text/html; charset=utf-8", ".LICENSE": "text/plain; charset=utf-8"}
# name -> (bytes, content type, version): read once; the shell names them with ?v=version so a
# browser keeps them until the package changes
STATIC = {}
for _f in resources.files(__package__).joinpath("static").iterdir():
    _suffix = "." + _f.name.rsplit(".", 1)[-1]
    if _suffix in STATIC_TYPES:
        _data = _f.read_bytes()
        STATIC[_f.name] = (_data, STATIC_TYPES[_suffix], hashlib.sha256(_data).hexdigest()[:12])
PAGES = ("/", "/logs", "/compare", "/models/{model_id}", "/axes/{antenna}/{axis}")
# no script from anywhere but this server, no framing (clickjacking), no form posted elsewhere
CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
       "connect-src 'self'; frame-ancestors 'none'; form-action 'self'; base-uri 'none'")
HEADERS = {"Content-Security-Policy": CSP, "X-Content-Type-Options": "nosniff", "Referrer-Policy": "same-origin",
           "Cache-Control": "no-store"}


def _shell(auth: bool) -> bytes:
    text = STATIC["index.html"][0].decode()
    for name, (_, _, version) in STATIC.items():
        text = text.replace(f'"/static/{name}"', f'"/static/{name}?v={version}"')
    return text.replace("{{auth}}", "token" if auth else "none").encode()


LOGIN = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1">
<title>antid — sign in</title><link rel="icon" href="data:,">
<style>
body {{ font: 15px/1.4 system-ui, sans-serif; background: #f4f6f8; color: #1c2530; display: grid;
       place-items: center; min-height: 90vh; margin: 0 }}
form {{ background: #fff; padding: 2em 2.4em; border-radius: 8px; box-shadow: 0 1px 4px #0002; min-width: 20em }}
h1 {{ font-size: 1.3em; margin: 0 0 .2em }} p {{ color: #566; margin: 0 0 1.2em }}
input[type=password] {{ width: 100%; box-sizing: border-box; padding: .55em; font: inherit; margin: .3em 0 1em;
                       border: 1px solid #bcc; border-radius: 4px }}
button {{ padding: .55em 1.4em; font: inherit; background: #1f5fa8; color: #fff; border: 0; border-radius: 4px }}
.error {{ color: #b00020 }}
</style></head>
<body><form method="post" action="/login" id="login">
<h1>antid</h1><p>The servo axes' models of this observatory.</p>
{error}<label for="token">Token</label>
<input type="password" id="token" name="token" autocomplete="current-password" autofocus required>
<input type="hidden" name="next" value="{next}">
<button type="submit">Sign in</button>
</form></body></html>
"""


def login_page(next_path: str = "/", error: str | None = None, status: int = 401) -> HTMLResponse:
    """The login form (self-contained: served before any session), ``status`` 401 by default.

    Parameters
    ----------
    next_path : str
        Where to go after signing in.
    error : str, optional
        A line to show above the form.
    status : int
        The HTTP status.

    Returns
    -------
    HTMLResponse
        The page, with ``WWW-Authenticate`` when 401.
    """
    body = LOGIN.format(next=html.escape(_local(next_path)),
                        error=f'<p class="error" role="alert">{html.escape(error)}</p>' if error else "")
    headers = dict(HEADERS)
    if status == 401:
        headers["WWW-Authenticate"] = 'Bearer realm="antid"'
    return HTMLResponse(body, status_code=status, headers=headers)


def _local(path: str) -> str:
    """``path`` if it is a path on this server (``/x``), else ``/``: no open redirect."""
    return path if path.startswith("/") and not path.startswith(("//", "/\\")) else "/"


def _token(request: Request) -> str | None:
    return request.app.state.services.settings.token


def _signed_in(request: Request, token: str) -> bool:
    m = _BEARER.fullmatch(request.headers.get("authorization", ""))
    given = m.group(1) if m else ""
    return (hmac.compare_digest(given.encode(), token.encode())
            or valid_session(token, request.cookies.get(COOKIE)) and same_origin(request))


def _page_allowed(request: Request) -> Response | None:
    """None when the page may be served; else the answer (the login form, or the API's refusal)."""
    token = _token(request)
    if token is None:
        _check_unauthenticated(request, marked=False)
        return None
    if _signed_in(request, token):
        return None
    target = request.url.path + (f"?{request.url.query}" if request.url.query else "")
    return login_page(target)


async def page(request: Request) -> Response:
    """A page of the site: the shell, whose script draws the page its path names.
    """
    refused = _page_allowed(request)
    if refused is not None:
        return refused
    return Response(_shell(_token(request) is not None), media_type="text/html; charset=utf-8", headers=HEADERS)


for _path in PAGES:
    router.add_api_route(_path, page, methods=["GET"], response_class=HTMLResponse)


@router.get("/static/{name}")
async def static(name: str, request: Request) -> Response:
    """A file of ``static/`` (behind the same auth as the pages)."""
    refused = _page_allowed(request)
    if refused is not None:
        return refused
    if name not in STATIC or name == "index.html":
        raise HTTPException(404, f"no static file {name!r}")
    data, media, version = STATIC[name]
    cache = "private, max-age=31536000, immutable" if request.query_params.get("v") == version else "no-cache"
    return Response(data, media_type=media, headers={"Cache-Control": cache, "X-Content-Type-Options": "nosniff"})


@router.get("/login")
async def login_form(request: Request, next: str = "/") -> Response:
    """The login form; signed in already (or no token): the page asked for."""
    token = _token(request)
    if token is None or _signed_in(request, token):
        return RedirectResponse(_local(next), status_code=303)
    return login_page(next, status=200)


@router.post("/login")
async def login(request: Request, token: Annotated[str, Form(max_length=4096)] = "",
                next: Annotated[str, Form(max_length=2000)] = "/") -> Response:
    """Check the token; right: the session cookie and a redirect to ``next``; wrong: the form again (401).
    """
    expected = _token(request)
    if expected is None:
        return RedirectResponse(_local(next), status_code=303)
    if not same_origin(request):   # another site's form: it must not sign this browser in
        raise HTTPException(403, "a sign-in from another site's page is refused")
    if not hmac.compare_digest(token.strip().encode(), expected.encode()):
        return login_page(next, error="That is not the token of this server.")
    r = RedirectResponse(_local(next), status_code=303)
    r.set_cookie(COOKIE, make_session(expected), max_age=SESSION_TTL_S, path="/", httponly=True, samesite="strict",
                 secure=request.url.scheme == "https")
    return r


@router.post("/logout")
async def logout(request: Request) -> Response:
    """End the session (the cookie is cleared) and show the login form.
    """
    if not same_origin(request):
        raise HTTPException(403, "a sign-out from another site's page is refused")
    r = RedirectResponse("/login?next=" + quote(_local(request.query_params.get("next", "/"))), status_code=303)
    r.delete_cookie(COOKIE, path="/", httponly=True, samesite="strict")
    return r
