"""What the replanning service holds once, for one vehicle or a fleet: the survey and its grid,
the obstacle map and its intake (API, watched folder, sonar), the event log and the state folder,
the HTTP server, the folder watcher and the control loop's lifecycle. :class:`ServiceCore` is the
base of :class:`gbnn_mission.service.runner.Service`, which gives it its coverage map
(``covered``, ``_coverage_changed``), its tracks (``_take_tracks``) and the loop's tick (``_tick``).
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from gbnn_mission.errors import GBNNMissionError, InputError
from gbnn_mission.export import views
from gbnn_mission.geo.gridding import grid_survey
from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.replan import obstacles as obs
from gbnn_mission.replan.obstacle_map import ObstacleMap
from gbnn_mission.service.config import ServiceConfig
from gbnn_mission.service.state import StateStore, fingerprint
from gbnn_mission.transport.params import check_acceptance_radius

#: the state files are written at most this often by the control loop (wall seconds)
SAVE_EVERY_S = 0.5
log = logging.getLogger("gbnn_mission.service")


class ServiceCore:
    """The survey, its obstacles, its state folder and the threads' lifecycle (module doc).
    ``fingerprint_extra``: what else names the state folder's survey (a fleet's vehicle names)."""

    def __init__(self, cfg: ServiceConfig, *, fingerprint_extra: tuple = ()):
        self.cfg = cfg
        s = cfg.survey
        self.survey = Survey.from_file(s.file, obstacles=s.obstacles, clearance=s.clearance_m)
        self.grid = grid_survey(self.survey, cell_size=s.cell_size_m, lane_angle=s.lane_angle, crs=s.crs)
        self.base_free = self.grid.navigable.copy()
        m = cfg.mission
        if m.acceptance_radius_m:  # set on the vehicle (WPNAV_RADIUS) at start, not in param2
            check_acceptance_radius(m.acceptance_radius_m, option="mission.acceptance_radius_m")
        self.options = MissionOptions(depth=m.depth_m, altitude=m.altitude_m, speed=m.speed_m_s, end=m.end,
                                      max_items=m.max_items, name=self.survey.name)
        fp = fingerprint(s.file.read_bytes(), *[p.read_bytes() for p in s.obstacles],
                         repr((s.cell_size_m, s.lane_angle, s.clearance_m, s.crs)), *fingerprint_extra)
        self.fingerprint = fp
        self.store = StateStore(cfg.service.state_dir, fp)
        self._lock = threading.RLock()
        self._save_lock = threading.Lock()  # one writer of the state files at a time, never under _lock
        self._stop = threading.Event()
        self._wake = threading.Event()
        self.obstacles = ObstacleMap(self.grid)
        saved = self.store.load_obstacles()
        for o in obs.from_collection(saved) if saved else []:
            self.obstacles.put(o)
        self.state = "starting"
        self.last_error = ""
        self._dirty = False                    # the obstacle map changed since the last plan
        self._changed_at: float | None = None  # when it changed first since then (monotonic)
        self._dirty_reason = ""
        self._obstacles_unsaved = False
        self._retry_at: float | None = None
        self._last_save = 0.0
        self._threads: list[threading.Thread] = []
        self._http = None
        self.api_port: int | None = None

    # -- the map and its obstacles (the API, the folder watcher, the sonar) -------------------

    def free(self) -> np.ndarray:
        """Navigable cells now: the survey's, less every dynamic obstacle's."""
        with self._lock:
            return self.obstacles.free()

    def _hazards(self):
        with self._lock:
            return self.obstacles.hazards_m()

    def add_obstacles(self, text: str, *, source: str) -> list[str]:
        """Add a GeoJSON obstacle layer; returns the ids. Raises :class:`InputError` (also for a
        buffer_m over ``service.max_buffer_m``, or more than ``service.max_obstacles`` in all).
        Obstacles wholly outside the survey area are stored but ask for no replan."""
        sv = self.cfg.service
        layer = obs.parse_layer(text, source=source, default_clearance=sv.obstacle_clearance_m,
                                max_buffer_m=obs.buffer_limit(sv, self.grid))
        with self._lock:
            obs.check_count(self.obstacles.items, layer, limit=sv.max_obstacles, source=source)
            for o in layer:
                self.obstacles.put(o)
            self._obstacles_edited(f"{len(layer)} obstacle(s) from {source}: {', '.join(o.id for o in layer)}",
                                    layer)
        return [o.id for o in layer]

    def remove_obstacle(self, oid: str) -> bool:
        with self._lock:
            gone = self.obstacles.items.get(oid)
            if not self.obstacles.remove(oid):
                return False
            self._obstacles_edited(f"obstacle {oid} removed", [gone])
            return True

    def replace_source(self, source: str, layer: list) -> None:
        """The watched folder's file changed: its obstacles are replaced by ``layer``. Raises
        :class:`InputError` (nothing changed) if that makes more than ``service.max_obstacles``."""
        with self._lock:
            obs.check_count(self.obstacles.items, layer, limit=self.cfg.service.max_obstacles, source=source,
                            replacing=source)
            old = [o for o in self.obstacles.items.values() if o.source == source]
            self.obstacles.replace_source(source, layer)
            self._obstacles_edited(f"{source}: {len(layer)} obstacle(s)", old + list(layer))

    def _add_sonar_contact(self, scans, who: str = "") -> None:
        """A vehicle's sonar scans (:class:`~gbnn_mission.replan.obstacle_map.SonarScans`) ->
        an obstacle of the contacts on cells still free, and a replan (service.sonar)."""
        with self._lock:
            o = scans.contact(self.obstacles, self.cfg.service.sonar_clearance_m)
            if o is not None:
                self.obstacles.put(o)
                self._changed(f"sonar contact ({o.id}){' from ' + who if who else ''}")

    def _obstacles_edited(self, reason: str, touched: list) -> None:
        """Obstacles ``touched`` were added or removed (under the lock): a replan is asked for
        (:meth:`_changed`) unless every one is wholly outside the survey area; then they are only
        stored and reported (a vehicle is never held for a point on the other side of the world)."""
        if not obs.needs_replan(self.grid, touched):
            self._obstacles_unsaved = True  # written by the control loop, or here without one
            if not self._looping():
                self._persist(force=True)
            self.event("obstacles", f"{reason}: wholly outside the survey area, stored; no replan",
                       outside=[o.id for o in touched])
            return
        self._changed(reason)
        if not self.obstacles.free().any():
            self.event("no-navigable-cell", obs.nothing_navigable(self.grid, self.covered()))

    def _changed(self, reason: str) -> None:
        # the control loop first (it holds the vehicle if the obstacle is in its way); the file
        # is written by the loop after that (an fsync can take a second on a busy disk)
        if not self._dirty:
            self._changed_at = time.monotonic()  # the replan's latency counts from here
        self._dirty = True
        self._dirty_reason = reason
        self._obstacles_unsaved = True
        self._wake.set()
        if not self._looping():
            self._persist(force=True)  # no control loop to do it (not started, or stopped)
        self.event("obstacles", reason)

    # -- events, state files, views -----------------------------------------------------------

    def event(self, kind: str, message: str = "", **extra) -> None:
        self.store.append_event({"t": time.time(), "kind": kind, "message": message, **extra})

    def _report(self, err: Exception, where: str) -> None:
        """An error a thread goes on after: the event log and last_error say it, the log has the
        traceback of one that is not ours (a fault, not a refusal)."""
        if not isinstance(err, GBNNMissionError):
            log.exception(where)
        self.last_error = f"{type(err).__name__}: {err}"
        self.event("error", self.last_error)

    def _persist(self, force: bool = False) -> None:
        """Write what changed (obstacles, covered cells, tracks), at most every SAVE_EVERY_S:
        a snapshot under the lock, written after it (an fsync can take a second on a busy disk,
        and an obstacle posted meanwhile must not wait for it)."""
        now = time.monotonic()
        if not force and now - self._last_save < SAVE_EVERY_S:
            return
        self._last_save = now
        obstacles = covered = None
        with self._lock:
            if self._obstacles_unsaved or force:
                obstacles = self.obstacles.collection()
                self._obstacles_unsaved = False
            if self._coverage_changed() or force:
                covered = self.covered()
            tracks = self._take_tracks()
        with self._save_lock:  # one writer at a time (the files' temporary names are fixed)
            if obstacles is not None:
                self.store.save_obstacles(obstacles)
            if covered is not None:
                self.store.save_covered(covered)
            for store, fixes in tracks:
                store.append_track(fixes)

    def survey_geojson(self) -> dict:
        return views.survey_layer(self.grid)

    def obstacles_geojson(self) -> dict:
        with self._lock:
            return self.obstacles.collection()

    def covered_geojson(self) -> dict:
        with self._lock:
            return views.covered_runs(self.grid, self.covered())

    # -- threads ------------------------------------------------------------------------------

    def _looping(self) -> bool:
        return any(t.is_alive() for t in self._threads)

    def _spawn(self, fn, name: str) -> None:
        t = threading.Thread(target=fn, name=f"service-{name}", daemon=True)
        t.start()
        self._threads.append(t)

    def _start_http_and_watcher(self) -> None:
        """The HTTP API (HTTPS with service.tls_cert / tls_key) and the watched folder."""
        from gbnn_mission.service.api import make_server
        sv = self.cfg.service
        self._http = make_server(self)
        self._spawn(self._http.run, "http")
        end = time.monotonic() + 10
        while not self._http.started:
            if time.monotonic() > end or not self._threads[-1].is_alive():
                raise InputError(f"the HTTP API could not listen on {sv.host}:{sv.port} (port in use?)")
            time.sleep(0.02)
        self.api_port = self._http.servers[0].sockets[0].getsockname()[1]
        if sv.watch_dir is not None:
            from gbnn_mission.service.watcher import FolderWatcher
            self._spawn(FolderWatcher(self, sv.watch_dir, sv.watch_interval_s).run, "watcher")

    def _stop_threads(self) -> None:
        """Stop the loop, the HTTP server and the watcher (bounded); flush the state files."""
        self._stop.set()
        self._wake.set()
        if self._http is not None:
            self._http.should_exit = True
        for t in self._threads:
            t.join(10)
        self._threads.clear()
        self._persist(force=True)

    def wait_done(self, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end and self.state != "done" and not self._stop.is_set():
            time.sleep(0.05)
        return self.state == "done"

    def _loop(self) -> None:
        self._last_save = 0.0
        while not self._stop.is_set():
            self._wake.wait(0.05)
            self._wake.clear()
            try:
                self._tick()
            except Exception as err:  # reported, never a crash; the vehicles keep holding
                self._report(err, "service control loop")
                self._retry_at = time.monotonic() + self.cfg.service.retry_delay_s
