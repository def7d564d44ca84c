"""The page's session: a signed cookie given for the server's token, and what a request made with it must show.

With a token configured, the login form (``service.web.router``) takes the token once and
answers with the cookie ``antid_session`` = ``EXPIRY.NONCE.MAC``: ``MAC`` is HMAC-SHA256 of
``EXPIRY.NONCE`` under a key derived from the token (HMAC-SHA256(token, "antid web session")),
so the server keeps no session table, a restart keeps sessions, and changing the token ends
them all; the cookie never holds the token. It is ``HttpOnly`` (no script reads it),
``SameSite=Strict`` (no other site's page makes the browser send it), ``Path=/``, ``Secure``
when the page came over HTTPS, and lasts ``SESSION_TTL_S``.

Cross-site requests: a request authenticated by the cookie rather than the bearer token must
also carry no ``Origin`` but this server's (403), no ``Sec-Fetch-Site`` but ``same-origin`` or
``none`` (403), and, for a write (POST, DELETE), the header ``X-Antid-Request``, which no form or
simple request can send and which another origin could only add after a CORS preflight that
this server never grants (403). The page's scripts send it on every call.
"""
from __future__ import annotations

import hashlib
import hmac
import secrets
import time

from fastapi import HTTPException, Request

__all__ = ["COOKIE", "SESSION_TTL_S", "check_cookie_request", "make_session", "same_origin", "valid_session"]

COOKIE = "antid_session"
SESSION_TTL_S = 12 * 3600           # a control-room shift
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
SAME_SITE_FETCH = frozenset({"same-origin", "none"})   # Sec-Fetch-Site of the page itself, or a typed URL


def _key(token: str) -> bytes:
    return hmac.new(token.encode(), b"antid web session", hashlib.sha256).digest()


def _mac(token: str, payload: str) -> str:
    return hmac.new(_key(token), payload.encode(), hashlib.sha256).hexdigest()


def make_session(token: str, now: float | None = None) -> str:
    """A new session cookie value for the server's ``token``.

    Parameters
    ----------
    token : str
        The server's token.
    now : float, optional
        The time (Unix seconds); default now.

    Returns
    -------
    str
        ``EXPIRY.NONCE.MAC`` (module docstring).

    Examples
    --------
    >>> value = make_session("s3cret", now=1000.0)
    >>> valid_session("s3cret", value, now=1001.0), valid_session("other", value, now=1001.0)
    (True, False)
    >>> valid_session("s3cret", value, now=1000.0 + SESSION_TTL_S + 1)          # expired
    False
    """
    expiry = int((time.time() if now is None else now) + SESSION_TTL_S)
    payload = f"{expiry}.{secrets.token_hex(16)}"
    return f"{payload}.{_mac(token, payload)}"


def valid_session(token: str, value: str | None, now: float | None = None) -> bool:
    """Whether ``value`` is an unexpired session cookie given for ``token``.

    Parameters
    ----------
    token : str
        The server's token.
    value : str or None
        The cookie's value.
    now : float, optional
        The time (Unix seconds); default now.

    Returns
    -------
    bool
        True when its MAC is right (compared in constant time) and it has not expired.

    Examples
    --------
    >>> valid_session("s3cret", None), valid_session("s3cret", "1.2.3"), valid_session("s3cret", "garbage")
    (False, False, False)
    """
    if not value or value.count(".") != 2:
        return False
    payload, mac = value.rsplit(".", 1)
    if not hmac.compare_digest(mac.encode(), _mac(token, payload).encode()):
        return False
    expiry = payload.split(".", 1)[0]
    return expiry.isdigit() and int(expiry) > (time.time() if now is None else now)


def same_origin(request: Request) -> bool:
    """Whether the request's ``Origin`` (if sent) is its ``Host`` and its ``Sec-Fetch-Site`` (if sent)
    says this server's own page or a typed URL.

    Parameters
    ----------
    request : Request
        The request.

    Returns
    -------
    bool
        False for a request another site's page made.
    """
    origin = request.headers.get("origin")
    host = request.headers.get("host", "").strip().lower()
    if origin is not None and origin.split("://", 1)[-1].rstrip("/").lower() != host:
        return False
    site = request.headers.get("sec-fetch-site")
    return site is None or site in SAME_SITE_FETCH


def check_cookie_request(request: Request) -> None:
    """Refuse a cookie-authenticated request another site could have made (module docstring).

    Parameters
    ----------
    request : Request
        A request whose session cookie is valid.

    Raises
    ------
    HTTPException
        403: a foreign ``Origin`` or ``Sec-Fetch-Site``, or a write without ``X-Antid-Request``.
    """
    if not same_origin(request):
        raise HTTPException(403, "a request with the session cookie from another site is refused")
    if request.method not in SAFE_METHODS and "x-antid-request" not in request.headers:
        raise HTTPException(403, f"a {request.method} with the session cookie needs the header X-Antid-Request: 1 "
                                 "(the page sends it; programs use the bearer token)")
