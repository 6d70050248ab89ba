"""The service's HTTP API (FastAPI), and the page that shows the survey live.

    GET    /                       the live map page (Leaflet over service.tiles_url, OSM's by default; no CDN)
    GET    /static/{name}          the page's Leaflet and map script, shipped in the package
    GET    /api/status             state, coverage, vehicle, mission version, last events
    GET    /api/mission            the mission on the vehicle (items) and its planned cell path
    GET    /api/mission.geojson    the planned remainder as GeoJSON
    GET    /api/covered.geojson    covered cells (row runs merged into rectangles)
    GET    /api/track.geojson      the vehicle's track
    GET    /api/survey.geojson     the survey area and the grown obstacles
    GET    /api/obstacles.geojson  the dynamic obstacles
    POST   /api/obstacles          body: a GeoJSON obstacle layer -> 202 {"ids": [...]}
    DELETE /api/obstacles/{id}     -> 202, or 404 for an unknown id

A fleet (``[[vehicle]]`` entries, the same :class:`gbnn_mission.service.runner.Service`) answers the
same requests: the status adds ``vehicles`` (one entry each: name, colour, state, mission version,
position, share), ``/api/mission`` adds every vehicle's items, and the mission and track GeoJSON
carry one feature per vehicle with ``vehicle`` and ``colour``.

Bound to a loopback address by default. Off loopback a bearer token is required on every
request under ``/api/`` (the config refuses to start without one); the live page and its static
scripts, which hold no survey data, are served without it, and the page sends the token it is
given (``/#token=...``, or a form when the API answers 401). Request bodies are capped at
``max_body_bytes`` (413 beyond). Nothing in a request names a file path: obstacle ids are
checked against a tame alphabet and only ever used as keys.

Against web pages on the operator's machine (docs/service-api.md), every request is refused
unless its Host header is one of the service's names (421: DNS rebinding), and unless its Origin
header, when it has one, is the service's own or in ``service.allowed_origins`` (403); a write
must be ``application/json`` or ``application/geo+json`` (415: a page of another site can send
text/plain or a form without the browser asking first). JSON nested deeper than
:data:`gbnn_mission.textio.MAX_JSON_DEPTH` is a 400.
"""

from __future__ import annotations

import hmac
import html
import ipaddress
import json
from importlib import resources
from urllib.parse import urlsplit

from fastapi import FastAPI, Request
from fastapi.responses import HTMLResponse, JSONResponse, Response

from gbnn_mission.errors import InputError
from gbnn_mission.replan.obstacles import check_id
from gbnn_mission.service.config import ServiceSection, normal_origin
from gbnn_mission.textio import check_json_depth

#: what /static/ serves (gbnn_mission/static/...): a fixed list, so a request never names a file
STATIC = {
    "gbnnmap.js": "text/javascript",
    "leaflet/leaflet.js": "text/javascript",
    "leaflet/leaflet.css": "text/css",
    "leaflet/LICENSE": "text/plain",
    **{f"leaflet/images/{n}": "image/png" for n in (
        "layers.png", "layers-2x.png", "marker-icon.png", "marker-icon-2x.png", "marker-shadow.png")},
}


#: the media types a write may carry (GeoJSON's own, RFC 7946, and plain JSON)
JSON_TYPES = ("application/json", "application/geo+json")


def _error(status: int, msg: str) -> JSONResponse:
    return JSONResponse({"error": msg}, status_code=status)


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


def host_allowed(name: str | None, sv: ServiceSection) -> bool:
    """True if a request whose Host is ``name`` (:func:`host_name`) is for this service: one of
    ``sv.host_names``, or any IP address when bound to all of them (0.0.0.0, ::). A name the
    service does not know is how a DNS-rebinding page reaches it."""
    if name is None:
        return False
    if name in sv.host_names:
        return True
    if sv.host == "localhost" or not ipaddress.ip_address(sv.host).is_unspecified:
        return False
    try:  # bound to every address: a browser that asks by address is not fooled by a name
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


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


def live_page(page: str, basemap) -> str:
    """The live page ``page`` (static/service.html) over ``basemap``'s tiles
    (:class:`gbnn_mission.report.tiles.Basemap`): its tile JSON and attribution filled in."""
    tiles = json.dumps(basemap.page_json(), separators=(",", ":")).replace("<", "\\u003c")
    return (page.replace('<script type="application/json" id="gbnn-tiles">{}</script>',
                         f'<script type="application/json" id="gbnn-tiles">{tiles}</script>', 1)
                .replace('<span id="basemap">&copy; OpenStreetMap contributors</span>',
                         f'<span id="basemap">{html.escape(basemap.attribution)}</span>', 1))


def create_app(service, *, token: str | None, max_body_bytes: int) -> FastAPI:
    """The ASGI app serving ``service`` (a :class:`gbnn_mission.service.runner.Service`, or a
    the same :class:`gbnn_mission.service.runner.Service` for a fleet)."""
    from gbnn_mission.report.tiles import Basemap
    app = FastAPI(title="gbnn-mission replanning service", docs_url=None, redoc_url=None)
    static = resources.files("gbnn_mission") / "static"
    cfg = getattr(service, "cfg", None)  # the page's tiles: service.tiles_url (OSM's without a config)
    basemap = cfg.service.basemap if cfg is not None else Basemap()
    sv = cfg.service if cfg is not None else ServiceSection()  # its names and allowed origins
    assets = {name: (static.joinpath(*name.split("/")).read_bytes(), mime) for name, mime in STATIC.items()}

    @app.middleware("http")
    async def guard(request: Request, call_next):
        host = request.headers.get("host", "")
        if not host_allowed(host_name(host), sv):
            return _error(421, f"Host {host!r} is not a name of this service (a page reaching it through "
                          "a name of its own, by DNS rebinding, is refused); use its address, or add the "
                          "name to service.allowed_hosts")
        origin = request.headers.get("origin")
        if origin is not None:
            given = normal_origin(origin)
            if given is None or (given != normal_origin(f"{request.url.scheme}://{host}")
                                 and given not in sv.allowed_origins):
                return _error(403, f"Origin {origin!r} is not this service's: a page of another site may not "
                              "use the API (add its origin to service.allowed_origins to let it)")
        public = request.method == "GET" and (request.url.path == "/" or request.url.path.startswith("/static/"))
        if token is not None and not public:  # the page and its scripts hold no survey data
            auth = request.headers.get("authorization", "")
            given = auth[7:] if auth.lower().startswith("bearer ") else ""
            if not hmac.compare_digest(given.encode(), token.encode()):
                return JSONResponse({"error": "missing or wrong bearer token"}, status_code=401,
                                    headers={"WWW-Authenticate": "Bearer"})
        if request.method in ("POST", "PUT", "PATCH"):
            kind = request.headers.get("content-type")
            if not json_media_type(kind):
                return _error(415, f"Content-Type {kind!r} is not taken: send the body as application/json "
                              "or application/geo+json (charset utf-8 at most); text/plain and forms are "
                              "what any web page can send without asking")
            length = request.headers.get("content-length")
            if length is not None and (not length.isdigit() or int(length) > max_body_bytes):
                return _error(413, f"request body over {max_body_bytes} bytes")
            body = b""
            async for chunk in request.stream():
                body += chunk
                if len(body) > max_body_bytes:
                    return _error(413, f"request body over {max_body_bytes} bytes")
            request.state.body = body
        return await call_next(request)

    @app.get("/", response_class=HTMLResponse)
    def page():
        return live_page((static / "service.html").read_text(), basemap)

    @app.get("/static/{name:path}")
    def asset(name: str):
        if name not in assets:
            return _error(404, f"no static file {name!r}: /static/ serves only the live page's own files")
        body, mime = assets[name]
        return Response(body, media_type=mime, headers={"Cache-Control": "max-age=3600"})

    @app.get("/api/status")
    def status():
        return service.status()

    @app.get("/api/mission")
    def mission():
        return service.mission_json()

    @app.get("/api/mission.geojson")
    def mission_geojson():
        return service.mission_geojson()

    @app.get("/api/covered.geojson")
    def covered():
        return service.covered_geojson()

    @app.get("/api/track.geojson")
    def track():
        return service.track_geojson()

    @app.get("/api/survey.geojson")
    def survey():
        return service.survey_geojson()

    @app.get("/api/obstacles.geojson")
    def obstacles():
        return service.obstacles_geojson()

    @app.post("/api/obstacles", status_code=202)
    def post_obstacles(request: Request):
        body = getattr(request.state, "body", b"")
        try:
            text = body.decode("utf-8")
        except UnicodeDecodeError:
            return _error(400, "request body is not UTF-8 text; send a GeoJSON obstacle layer")
        try:
            check_json_depth(text, source="api")
        except InputError as err:
            return _error(400, str(err))
        try:
            ids = service.add_obstacles(text, source="api")
        except InputError as err:
            return _error(422, str(err))
        return {"ids": ids}

    @app.delete("/api/obstacles/{oid}", status_code=202)
    def delete_obstacle(oid: str):
        try:
            oid = check_id(oid)
        except InputError as err:
            return _error(400, str(err))
        if not service.remove_obstacle(oid):
            return _error(404, f"no obstacle with id {oid!r}")
        return {"removed": oid}

    return app


def make_server(service):
    """A uvicorn server (not started) for ``service``'s app on its ``service.host``:``port``,
    over HTTPS when ``service.tls_cert`` and ``tls_key`` are set. Raises :class:`InputError`
    naming both files if they cannot be loaded (here, in the caller's thread: in the server's
    thread the failure would only be a thread that ended)."""
    import ssl

    import uvicorn
    sv = service.cfg.service
    tls = {} if sv.tls_cert is None else {"ssl_certfile": str(sv.tls_cert), "ssl_keyfile": str(sv.tls_key)}
    config = uvicorn.Config(create_app(service, token=sv.token, max_body_bytes=sv.max_body_bytes),
                            host=sv.host, port=sv.port, log_level="warning", lifespan="off",
                            access_log=False, **tls)
    try:
        config.load()
    except (OSError, ssl.SSLError) as err:
        raise InputError(f"service.tls_cert {sv.tls_cert} and service.tls_key {sv.tls_key}: cannot be loaded "
                         f"({err}); give a PEM certificate and its private key (unencrypted)") from err
    return uvicorn.Server(config)
