"""The service's HTTP API (FastAPI) and the page that shows the survey live. The endpoints and
every request refused, and why, are on docs/service-api.md; the Host and Origin rules are
:mod:`gbnn_mission.httpguard`. Nothing in a request names a file path: obstacle ids are checked
against a tame alphabet and only ever used as keys.
"""

from __future__ import annotations

import hmac
from importlib import resources

from fastapi import FastAPI, Request
from fastapi.responses import HTMLResponse, JSONResponse, Response

from gbnn_mission import httpguard
from gbnn_mission.errors import InputError
from gbnn_mission.replan.obstacles import check_id
from gbnn_mission.service.config import ServiceSection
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


def _error(status: int, msg: str) -> JSONResponse:
    return JSONResponse({"error": msg}, status_code=status)


def create_app(service, *, token: str | None, max_body_bytes: int) -> FastAPI:
    """The ASGI app serving ``service`` (a :class:`gbnn_mission.service.runner.Service`)."""
    from gbnn_mission.report.tiles import Basemap
    from gbnn_mission.report.webmap import live_page
    app = FastAPI(title="gbnn-mission replanning service", docs_url=None, redoc_url=None)
    static = resources.files("gbnn_mission") / "static"
    cfg = getattr(service, "cfg", None)  # the page's tiles: service.tiles_url (OSM's without a config)
    basemap = cfg.service.basemap if cfg is not None else Basemap()
    sv = cfg.service if cfg is not None else ServiceSection()  # its names and allowed origins
    assets = {name: (static.joinpath(*name.split("/")).read_bytes(), mime) for name, mime in STATIC.items()}

    @app.middleware("http")
    async def guard(request: Request, call_next):
        host = request.headers.get("host", "")
        if not httpguard.host_allowed(httpguard.host_name(host), names=sv.host_names, bound=sv.host):
            return _error(421, f"Host {host!r} is not a name of this service (a page reaching it through "
                          "a name of its own, by DNS rebinding, is refused); use its address, or add the "
                          "name to service.allowed_hosts")
        origin = request.headers.get("origin")
        if origin is not None:
            given = httpguard.normal_origin(origin)
            if given is None or (given != httpguard.normal_origin(f"{request.url.scheme}://{host}")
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
            if not httpguard.json_media_type(kind):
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

    def state_view(method: str):
        def view():
            return getattr(service, method)()
        return view

    for path, method in (("status", "status"), ("mission", "mission_json"), ("mission.geojson", "mission_geojson"),
                         ("covered.geojson", "covered_geojson"), ("track.geojson", "track_geojson"),
                         ("survey.geojson", "survey_geojson"), ("obstacles.geojson", "obstacles_geojson")):
        app.get(f"/api/{path}")(state_view(method))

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
