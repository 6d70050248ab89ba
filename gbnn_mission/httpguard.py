"""The rules by which the service's HTTP API (gbnn_mission/service/api.py) tells a request meant
for it from one a web page on the operator's machine makes (docs/service-api.md): the names in a
Host header (DNS rebinding), an Origin, the media type of a write. Pure functions of text."""

from __future__ import annotations

import ipaddress
from urllib.parse import urlsplit

#: the media types a write may carry (GeoJSON's own, RFC 7946, and plain JSON)
JSON_TYPES = ("application/json", "application/geo+json")


def is_ip(text: str) -> bool:
    """True if ``text`` is an IPv4 or IPv6 address."""
    try:
        ipaddress.ip_address(text)
    except ValueError:
        return False
    return True


def normal_origin(text: str) -> str | None:
    """``scheme://host[:port]`` as a browser's Origin header writes it (lower case, the default
    port left out), or None if ``text`` is not an http(s) origin (a path, "null", ...).

    >>> normal_origin("HTTPS://Ops.Example:443/")
    'https://ops.example'
    """
    try:
        u = urlsplit(text.strip())
        port = u.port
    except ValueError:
        return None
    if u.scheme not in ("http", "https") or not u.hostname or u.path not in ("", "/") or u.query or u.fragment \
            or u.username is not None:
        return None
    host = f"[{u.hostname}]" if ":" in u.hostname else u.hostname
    default = 443 if u.scheme == "https" else 80
    return f"{u.scheme}://{host}" + (f":{port}" if port not in (None, default) else "")


def normal_host(name: str) -> str | None:
    """A host name or address as the Host header's :func:`host_name` gives it (lower case, IPv6
    without brackets, no trailing dot), or None if ``name`` is not one (a scheme, a port, a path).

    >>> normal_host("Survey-PC.local."), normal_host("[::1]"), normal_host("http://a")
    ('survey-pc.local', '::1', None)
    """
    bare = name.strip().lower().removeprefix("[").removesuffix("]").rstrip(".")
    if not bare or any(ch in bare for ch in "/@ *") or (":" in bare and not is_ip(bare)):
        return None
    return bare


def host_name(header: str) -> str | None:
    """The host of a Host header (lower case, IPv6 without brackets, the port left off), or
    None if it is not ``host[:port]``.

    >>> host_name("Evil.Example:8765"), host_name("[::1]:8765"), host_name("a/b")
    ('evil.example', '::1', None)
    """
    try:
        u = urlsplit("//" + header.strip())
        u.port  # noqa: B018 (raises ValueError on a bad port)
    except ValueError:
        return None
    if not u.hostname or u.username is not None or u.path or u.query or u.fragment:
        return None
    return u.hostname.rstrip(".")


def host_allowed(name: str | None, *, names, bound: str) -> bool:
    """True if a request whose Host is ``name`` (:func:`host_name`) is for a service bound to
    ``bound`` that answers to ``names``: one of them, or any IP address when bound to all of them
    (0.0.0.0, ::). A name the service does not know is how a DNS-rebinding page reaches it."""
    if name is None:
        return False
    if name in names:
        return True
    if bound == "localhost" or not ipaddress.ip_address(bound).is_unspecified:
        return False
    # bound to every address: a browser that asks by address is not fooled by a name
    return is_ip(name)


def json_media_type(content_type: str | None) -> bool:
    """True for ``application/json`` or ``application/geo+json``, with at most a UTF-8 charset."""
    if not content_type:
        return False
    kind, *params = [p.strip().lower() for p in content_type.split(";")]
    if kind not in JSON_TYPES:
        return False
    for p in params:
        name, _, value = p.partition("=")
        if name.strip() != "charset" or value.strip().strip('"') not in ("utf-8", "utf8"):
            return False
    return True
