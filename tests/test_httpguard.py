"""httpguard.py: the Host, Origin and media-type rules of the service's API, as text."""

import pytest

from gbnn_mission.httpguard import (
    host_allowed,
    host_name,
    is_ip,
    json_media_type,
    normal_host,
    normal_origin,
)

NAMES = frozenset({"127.0.0.1", "localhost", "::1"})


@pytest.mark.parametrize("text, origin", [
    ("HTTPS://Ops.Example:443/", "https://ops.example"),
    ("http://127.0.0.1:8765", "http://127.0.0.1:8765"),
    ("http://[::1]:80", "http://[::1]"),
    ("null", None), ("file:///tmp/a.html", None), ("http://a.example/page", None),
    ("http://user@a.example", None), ("http://a.example:99999", None),
])
def test_an_origin_is_written_as_a_browser_writes_it(text, origin):
    assert normal_origin(text) == origin


@pytest.mark.parametrize("header, name", [
    ("Evil.Example:8765", "evil.example"), ("[::1]:8765", "::1"), ("127.0.0.1", "127.0.0.1"),
    ("a.example.", "a.example"), ("a/b", None), ("u@a.example", None), ("a:port", None), ("", None),
])
def test_the_host_of_a_host_header(header, name):
    assert host_name(header) == name


def test_a_configured_host_name_is_taken_as_the_header_gives_it():
    assert normal_host(" Survey-PC.local. ") == host_name("survey-pc.local:8765") == "survey-pc.local"
    assert normal_host("[::1]") == "::1"
    for bad in ("http://a", "a:8765", "*.example", "", "a b"):
        assert normal_host(bad) is None


def test_only_the_service_names_or_any_address_when_bound_to_all():
    assert host_allowed("localhost", names=NAMES, bound="127.0.0.1")
    assert not host_allowed("evil.example", names=NAMES, bound="127.0.0.1")
    assert not host_allowed("10.0.0.5", names=NAMES, bound="127.0.0.1")
    assert not host_allowed(None, names=NAMES, bound="0.0.0.0")
    assert host_allowed("10.0.0.5", names=NAMES, bound="0.0.0.0")
    assert host_allowed("fe80::1", names=NAMES, bound="::")
    assert not host_allowed("evil.example", names=NAMES, bound="0.0.0.0")  # a name: DNS rebinding


def test_a_write_is_json_with_at_most_a_utf8_charset():
    assert json_media_type("application/json")
    assert json_media_type("Application/Geo+JSON; charset=\"UTF-8\"")
    for kind in (None, "", "text/plain", "application/x-www-form-urlencoded", "application/json; charset=latin-1",
                 "application/json; boundary=x"):
        assert not json_media_type(kind)


def test_is_ip():
    assert is_ip("127.0.0.1") and is_ip("::1") and not is_ip("localhost") and not is_ip("[::1]")
