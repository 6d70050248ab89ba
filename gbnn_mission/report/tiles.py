"""The basemap's tile source for the HTML maps (``plan --html`` and the service's live page).

A :class:`Basemap` is a Leaflet tile URL template and the attribution shown with it. The default
is OpenStreetMap's standard tiles; ``plan --html-tiles`` and ``service.tiles_url`` point the maps
at the user's own tile server or a provider that allows their use.

OpenStreetMap's tile policy requires a Referer from browsers, and a page opened from a file
(``file://``) sends none: OSM refuses such pages (docs/export.md, ``--html``).
Served over ``http://127.0.0.1`` (``gbnn-mission view FILE.html``, or ``serve``'s live page) the
page sends its origin as the Referer (:data:`REFERRER_POLICY`).

This module imports nothing but the standard library: ``view`` and the config use it.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass
from urllib.parse import urlsplit

from gbnn_mission.errors import InputError

OSM_TILES = "https://tile.openstreetmap.org/{z}/{x}/{y}.png"
OSM_ATTRIBUTION = "\u00a9 OpenStreetMap contributors"
OSM_ATTRIBUTION_HTML = '&copy; <a href="https://www.openstreetmap.org/copyright">OpenStreetMap</a> contributors'
#: what the pages send as Referer with a tile request: the page's origin (http://127.0.0.1:PORT/)
#: to another origin; nothing from a file:// page, whatever the policy
REFERRER_POLICY = "strict-origin-when-cross-origin"

#: the placeholders Leaflet's TileLayer fills in ({s} subdomain, {r} "@2x" on retina, {-y} TMS rows)
_PLACEHOLDERS = {"s", "z", "x", "y", "-y", "r"}


def check_tile_url(url: str, *, option: str = "--html-tiles") -> str:
    """``url`` when it is a usable Leaflet tile URL template: http(s), a host, and {z}, {x} and
    {y} (or {-y}) with no placeholder Leaflet cannot fill. Raises :class:`InputError` naming
    ``option`` and what to write instead.

    >>> check_tile_url("https://tiles.example.org/{z}/{x}/{y}.png")
    'https://tiles.example.org/{z}/{x}/{y}.png'
    """
    good = "https://tiles.example.org/{z}/{x}/{y}.png"
    example = (f"e.g. {option} '{good}'" if option.startswith("-")
               else f'e.g. {option.rsplit(".", 1)[-1]} = "{good}"')  # a config key: as TOML
    url = url.strip()
    parts = urlsplit(url)
    if parts.scheme.lower() not in ("http", "https") or not parts.netloc:
        raise InputError(f"{option} {url!r}: a tile URL must start with http:// or https:// and name "
                         f"a host ({example})")
    found = set(re.findall(r"\{([^{}]*)\}", url))
    missing = [p for p in ("z", "x") if p not in found] + ([] if found & {"y", "-y"} else ["y"])
    if missing:
        raise InputError(f"{option} {url!r}: a tile URL needs the placeholders {{z}}, {{x}} and {{y}} "
                         f"(missing {', '.join('{' + m + '}' for m in missing)}; {example})")
    unknown = sorted(found - _PLACEHOLDERS)
    if unknown:
        raise InputError(f"{option} {url!r}: unknown placeholder(s) {', '.join('{' + u + '}' for u in unknown)}: "
                         "Leaflet fills only {s}, {z}, {x}, {y}, {-y} and {r}")
    return url


@dataclass(frozen=True)
class Basemap:
    """A tile source: a URL template and its attribution, as plain text (shown as text, never
    parsed as HTML; OSM's own becomes its usual link to the copyright page)."""

    url: str = OSM_TILES
    attribution: str = OSM_ATTRIBUTION

    @classmethod
    def from_options(cls, url: str | None = None, attribution: str | None = None, *,
                     option: str = "--html-tiles") -> "Basemap":
        """The basemap of a URL template and an attribution text. No URL: OSM's tiles; another
        URL without attribution: "Tiles: HOST". Raises :class:`InputError` for a URL
        :func:`check_tile_url` refuses.

        >>> Basemap.from_options("https://t.example.org/{z}/{x}/{y}.png").attribution
        'Tiles: t.example.org'
        """
        if url is None or url.strip() == OSM_TILES:
            return cls(attribution=OSM_ATTRIBUTION if attribution is None else attribution)
        url = check_tile_url(url, option=option)
        return cls(url=url, attribution=f"Tiles: {urlsplit(url).hostname}" if attribution is None else attribution)

    @property
    def attribution_html(self) -> str:
        """The attribution for Leaflet (which sets it as HTML): the text escaped."""
        return OSM_ATTRIBUTION_HTML if self.attribution == OSM_ATTRIBUTION else html.escape(self.attribution)

    @property
    def is_osm(self) -> bool:
        return urlsplit(self.url).hostname == "tile.openstreetmap.org"

    def page_json(self) -> dict:
        """What the pages read from their ``<script id="gbnn-tiles">`` (static/gbnnmap.js)."""
        return {"url": self.url, "attribution": self.attribution_html, "osm": self.is_osm}
