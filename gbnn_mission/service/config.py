"""Service configuration: a TOML file validated by pydantic.

Relative paths in the file are relative to the file's folder. Every field is documented in
``configs/harbour.toml``; unknown keys are refused (a typo must not be silently ignored).
"""

from __future__ import annotations

import ipaddress
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from gbnn_mission.errors import InputError
from gbnn_mission.httpguard import is_ip, normal_host, normal_origin
from gbnn_mission.report.tiles import OSM_TILES, Basemap, check_tile_url


def _normalised(values: list[str], normal, what: str) -> list[str]:
    """Each of ``values`` as ``normal`` writes it; one it refuses (None) is not ``what``."""
    out = [normal(text) for text in values]
    for text, got in zip(values, out):
        if got is None:
            raise ValueError(f"{text!r} is not {what}")
    return out


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SurveySection(_Strict):
    file: Path
    obstacles: list[Path] = []
    cell_size_m: float = Field(gt=0)
    lane_angle: float | Literal["auto"] = "auto"
    clearance_m: float = Field(default=0.0, ge=0)
    crs: str | None = None
    #: "lanes" (survey-grade, the default) or "paper" (the paper's 8-neighbour rule)
    sweep: Literal["lanes", "paper"] = "lanes"
    #: a vehicle that starts outside the survey (at a dock) is refused farther than this, metres
    max_transit_m: float = Field(default=1000.0, ge=0)


class MissionSection(_Strict):
    depth_m: float | None = Field(default=None, ge=0)
    altitude_m: float | None = Field(default=None, gt=0)
    speed_m_s: float | None = Field(default=None, gt=0)
    acceptance_radius_m: float = Field(default=0.0, ge=0)
    end: Literal["surface", "rtl", "loiter"] = "loiter"
    max_items: int = Field(default=655, ge=3)

    @model_validator(mode="after")
    def _depth_or_altitude(self):
        if self.depth_m is not None and self.altitude_m is not None:
            raise ValueError("give depth_m or altitude_m, not both")
        return self


class VehicleSection(_Strict):
    connect: str
    transport: Literal["mavsdk", "pymavlink"] = "pymavlink"
    start: bool = True
    timeout_s: float = Field(default=10.0, gt=0)
    heartbeat_hz: float = Field(default=2.0, gt=0)
    #: the MAVLink ids we speak as: sysid 255 is ArduSub's SYSID_MYGCS (its GCS failsafe counts only
    #: that sysid's heartbeats), compid 195 our own (QGroundControl is 190, MAVProxy 230): docs/transport.md
    system_id: int = Field(default=255, ge=1, le=255)
    component_id: int = Field(default=195, ge=1, le=255)
    #: a fleet's vehicle: its name (default v1, v2, ... in the order of the [[vehicle]] entries)
    name: str | None = Field(default=None, pattern=r"^[A-Za-z0-9._-]{1,32}$")
    #: a fleet's vehicle: its dock "LAT,LON" (home for end = "rtl"; default the vehicle's home)
    dock: str | None = None
    #: no HEARTBEAT from the vehicle for this long (wall seconds): the link is lost, reported, reconnected
    link_timeout_s: float = Field(default=3.0, gt=0)
    #: reconnect attempts back off from 0.5 s, doubling up to this (wall seconds)
    reconnect_max_s: float = Field(default=4.0, gt=0)
    #: arm again and resume after a GCS failsafe (its STATUSTEXT says so) or a disarm found after a
    #: link loss; false: wait. Any other disarm (the operator, a leak, the battery) always waits
    rearm_after_failsafe: bool = True

    @field_validator("name")
    @classmethod
    def _name(cls, v: str | None) -> str | None:
        # it names the vehicle's state folder (state_dir/vehicles/NAME): "." or ".." would be
        # the fleet's own folder or the one above it
        if v is not None and set(v) == {"."}:
            raise ValueError(f"{v!r} names a folder of its own (state_dir/vehicles/{v}); give the vehicle a "
                             "name with a letter or digit")
        return v

    @field_validator("dock")
    @classmethod
    def _dock(cls, v: str | None) -> str | None:
        if v is not None:
            from gbnn_mission.geo.launch import parse_latlon
            try:
                parse_latlon(v, option="dock")
            except InputError as err:
                raise ValueError(str(err)) from None
        return v

    @property
    def dock_latlon(self) -> tuple[float, float] | None:
        from gbnn_mission.geo.launch import parse_latlon
        return None if self.dock is None else parse_latlon(self.dock, option="dock")


class FleetSection(_Strict):
    """How a fleet (``[[vehicle]]`` entries) is divided, and when a vehicle has dropped out."""
    #: how the cells left are divided (gbnn_mission.fleet.partition.METHODS)
    method: Literal["strips", "tour", "darp"] = "strips"
    #: least distance between two vehicles at the same estimated time (default 2 cell sizes)
    separation_m: float | None = Field(default=None, ge=0)
    #: no HEARTBEAT for this long (wall seconds): it drops out, while another can take its share
    silent_s: float = Field(default=3.0, gt=0)
    #: heard, with no failsafe text, and armed this long: a vehicle that dropped out rejoins (docs/fleet.md)
    rejoin_s: float = Field(default=5.0, ge=0)
    #: a STATUSTEXT containing one of these (any case; not the GCS failsafe's) drops the vehicle out
    failsafe_texts: list[str] = ["failsafe"]
    #: the longest wait between reconnects (caps vehicle.reconnect_max_s) and between connect tries
    reconnect_s: float = Field(default=1.0, gt=0)
    #: balancing rounds of a division (2 keeps a re-division within its 2 s: bench/fleet_serve.py)
    rounds: int = Field(default=2, ge=1)


class ServiceSection(_Strict):
    state_dir: Path = Path("state")
    #: replans judge the remainder by the water the tracks have not swept (docs/swath.md); false:
    #: by the cells not yet covered (quicker uploads, the edges round new obstacles left)
    replan_by_water: bool = True
    host: str = "127.0.0.1"
    port: int = Field(default=8765, ge=0, le=65535)
    token: str | None = None
    watch_dir: Path | None = None
    watch_interval_s: float = Field(default=1.0, gt=0)
    max_body_bytes: int = Field(default=1_000_000, gt=0)
    sonar: bool = True
    sonar_clearance_m: float = Field(default=2.0, ge=0)
    obstacle_clearance_m: float = Field(default=2.0, ge=0)
    retry_delay_s: float = Field(default=1.0, ge=0)
    retry_max_s: float = Field(default=30.0, gt=0)
    #: the live page's tile URL template ({z}, {x}, {y}) and attribution (another URL's: "Tiles: HOST")
    tiles_url: str = OSM_TILES
    tiles_attribution: str | None = None
    #: more names the API answers to in the Host header; any other is refused (docs/service-api.md)
    allowed_hosts: list[str] = []
    #: pages of other origins ("https://ops.example:8443") that may call the API from a browser
    allowed_origins: list[str] = []
    #: the largest obstacle clearance (buffer_m) taken, m (default: obstacles.default_max_buffer_m)
    max_buffer_m: float | None = Field(default=None, gt=0)
    #: obstacles from the API and the watched folder stored at once (sonar contacts not counted)
    max_obstacles: int = Field(default=1000, ge=1)
    #: serve the page and the API over HTTPS with this PEM certificate and its key (both or neither)
    tls_cert: Path | None = None
    tls_key: Path | None = None

    @field_validator("allowed_hosts")
    @classmethod
    def _allowed_hosts(cls, v: list[str]) -> list[str]:
        return _normalised(v, normal_host, "a host name or address (give it without scheme or port, e.g. "
                           "\"survey-pc.local\")")

    @field_validator("allowed_origins")
    @classmethod
    def _allowed_origins(cls, v: list[str]) -> list[str]:
        return _normalised(v, normal_origin, "an origin: give scheme://host[:port], e.g. "
                           "\"https://ops.example:8443\" (no path)")

    @model_validator(mode="after")
    def _tls_pair(self):
        if (self.tls_cert is None) != (self.tls_key is None):
            raise ValueError("give service.tls_cert and service.tls_key together (the certificate and "
                             "its private key, PEM files), or neither")
        return self

    @property
    def scheme(self) -> str:
        """``https`` with a certificate, else ``http``."""
        return "https" if self.tls_cert is not None else "http"

    @property
    def host_names(self) -> frozenset[str]:
        """The names the Host header may carry (lower case, IPv6 without brackets)."""
        names = {self.host.lower(), *self.allowed_hosts}
        if self.loopback:
            names |= {"localhost", "127.0.0.1", "::1"}
        return frozenset(names)

    @field_validator("tiles_url")
    @classmethod
    def _tiles_url(cls, v: str) -> str:
        try:
            return check_tile_url(v, option="service.tiles_url")
        except InputError as err:
            raise ValueError(str(err)) from None

    @property
    def basemap(self) -> Basemap:
        """The live page's tile source."""
        return Basemap.from_options(self.tiles_url, self.tiles_attribution, option="service.tiles_url")

    @field_validator("host")
    @classmethod
    def _host(cls, v: str) -> str:
        if v != "localhost" and not is_ip(v):
            raise ValueError(f"{v!r} is not an IP address (use 127.0.0.1 for loopback)")
        return v

    @property
    def loopback(self) -> bool:
        return self.host == "localhost" or ipaddress.ip_address(self.host).is_loopback

    @model_validator(mode="after")
    def _token_off_loopback(self):
        if not self.loopback and not self.token:
            raise ValueError(f"binding {self.host} (not loopback) requires a token: set service.token")
        if self.token is not None and len(self.token) < 16:
            raise ValueError("service.token must be at least 16 characters")
        return self


class ServiceConfig(_Strict):
    survey: SurveySection
    mission: MissionSection = MissionSection()
    #: the single [vehicle] table; with [[vehicle]] entries, the first of them
    vehicle: VehicleSection
    #: the [[vehicle]] entries of a fleet, each with a name (empty with a single [vehicle] table)
    vehicles: tuple[VehicleSection, ...] = ()
    fleet: FleetSection = FleetSection()
    service: ServiceSection = ServiceSection()
    source: Path | None = None

    @model_validator(mode="before")
    @classmethod
    def _vehicle_list(cls, data):
        # [[vehicle]] in TOML is a list under "vehicle": a fleet; [vehicle] a table: one vehicle
        if isinstance(data, dict) and isinstance(data.get("vehicle"), list):
            entries = data["vehicle"]
            if not entries:
                raise ValueError("vehicle: give at least one [[vehicle]] entry")
            named = [dict(e, name=e.get("name") or f"v{k + 1}") if isinstance(e, dict) else e
                     for k, e in enumerate(entries)]
            data = {**data, "vehicle": named[0], "vehicles": named}
        return data

    @model_validator(mode="after")
    def _distinct_vehicles(self):
        names = [v.name for v in self.vehicles]
        if len(set(names)) != len(names):
            raise ValueError(f"vehicle: two [[vehicle]] entries are named alike ({', '.join(names)}); "
                             "give each its own name")
        links = [v.connect for v in self.vehicles]
        if len(set(links)) != len(links):
            raise ValueError("vehicle: two [[vehicle]] entries have the same connect URL; each vehicle "
                             "needs its own link")
        return self

    @property
    def is_fleet(self) -> bool:
        """True when the config has [[vehicle]] entries (a fleet; the same service)."""
        return bool(self.vehicles)

    @classmethod
    def from_file(cls, path: str | Path) -> "ServiceConfig":
        """Read and validate a TOML config. Raises :class:`InputError` naming the bad key."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError as err:
            raise InputError(f"{path}: no such config file") from err
        except (OSError, UnicodeDecodeError) as err:
            raise InputError(f"{path}: cannot read config ({err})") from err
        except tomllib.TOMLDecodeError as err:
            raise InputError(f"{path}: not valid TOML ({err})") from err
        return cls.from_dict(data, base=path.parent, source=path)

    @classmethod
    def from_dict(cls, data: dict, *, base: Path = Path("."), source: Path | None = None) -> "ServiceConfig":
        try:
            cfg = cls.model_validate({**data, "source": source})
        except ValidationError as err:
            problems = err.errors()
            if isinstance(data.get("vehicle"), list):  # [[vehicle]]: its first entry is checked twice
                problems = [e for e in problems if tuple(e["loc"][:1]) != ("vehicle",)] or problems
            first = problems[0]
            loc = list(first["loc"])
            if loc[:1] == ["vehicles"] and len(loc) > 1:  # the [[vehicle]] entry, counted from 1
                loc = [f"vehicle[{int(loc[1]) + 1}]", *loc[2:]]
            where = ".".join(str(p) for p in loc) or "config"
            raise InputError(f"{source or 'config'}: {where}: {first['msg']}"
                             f"{f' ({len(problems)} problems in all)' if len(problems) > 1 else ''}"
                             ) from err
        return cfg._resolved(base)

    def _resolved(self, base: Path) -> "ServiceConfig":
        def r(p: Path | None) -> Path | None:
            return None if p is None else (p if p.is_absolute() else (base / p).resolve())
        survey = self.survey.model_copy(update={"file": r(self.survey.file),
                                                "obstacles": [r(p) for p in self.survey.obstacles]})
        service = self.service.model_copy(update={"state_dir": r(self.service.state_dir),
                                                  "watch_dir": r(self.service.watch_dir),
                                                  "tls_cert": r(self.service.tls_cert),
                                                  "tls_key": r(self.service.tls_key)})
        return self.model_copy(update={"survey": survey, "service": service})
