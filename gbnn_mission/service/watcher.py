"""A watched folder of GeoJSON obstacle files.

Every ``*.geojson`` file in the folder is an obstacle layer named by its file: a new or changed
file replaces that layer's obstacles, a deleted file removes them. Polling (every ``interval`` s,
on modification time and size) needs no extra dependency and works on network file systems,
where inotify does not. A file that cannot be used, whatever the reason, is reported once and
its previous obstacles kept; the thread never ends on a file (docs/service-api.md, "The watched
folder").
"""

from __future__ import annotations

import logging
from pathlib import Path

from gbnn_mission.errors import GBNNMissionError
from gbnn_mission.replan.obstacles import buffer_limit, parse_layer

log = logging.getLogger("gbnn_mission.service.watcher")


class FolderWatcher:
    def __init__(self, service, folder: Path, interval: float):
        self.service, self.folder, self.interval = service, Path(folder), interval
        self.seen: dict[str, tuple[float, int]] = {}
        self._folder_error = ""  # the folder's own error, reported once until it changes

    def scan(self) -> None:
        """One pass over the folder (also called by tests)."""
        try:
            files = {p.name: p for p in self.folder.glob("*.geojson") if p.is_file()}
        except OSError as err:
            if str(err) != self._folder_error:
                self._folder_error = str(err)
                self.service.event("watch-error", f"{self.folder}: {err}")
            return
        self._folder_error = ""
        for name, p in sorted(files.items()):
            try:
                st = p.stat()
            except OSError:
                continue  # gone since the listing: the next pass sees it deleted
            sig = (st.st_mtime, st.st_size)
            if self.seen.get(name) == sig:
                continue
            self.seen[name] = sig  # before it is read: a bad file is reported once, until it changes
            try:
                self._load(name, p)
            except Exception as err:  # any file, any fault: reported, and the other files go on
                if not isinstance(err, (GBNNMissionError, OSError, UnicodeDecodeError)):
                    log.exception("watched folder: %s", name)
                why = str(err) if isinstance(err, GBNNMissionError) else f"{type(err).__name__}: {err}"
                self.service.event("watch-error", f"{name}: {why}; its previous obstacles are kept", file=name)
        for name in [n for n in self.seen if n not in files]:
            del self.seen[name]
            try:
                self.service.replace_source(f"folder:{name}", [])
            except Exception as err:  # noqa: BLE001 (reported; the watcher goes on)
                log.exception("watched folder: %s removed", name)
                self.service.event("watch-error", f"{name} removed, yet its obstacles could not be: "
                                   f"{type(err).__name__}: {err}", file=name)

    def _load(self, name: str, p: Path) -> None:
        source = f"folder:{name}"
        sv = self.service.cfg.service
        layer = parse_layer(p.read_text(encoding="utf-8"), source=source, default_clearance=sv.obstacle_clearance_m,
                            max_buffer_m=buffer_limit(sv, self.service.grid))
        stem = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in Path(name).stem)
        layer = [type(o)(f"{stem}.{o.id}"[:64], o.geometry, o.clearance_m, o.source, o.label) for o in layer]
        self.service.replace_source(source, layer)

    def run(self) -> None:
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as err:  # reported; it is polled all the same (it may be mounted later)
            self.service.event("watch-error", f"{self.folder}: cannot create the watched folder ({err})")
        while not self.service._stop.wait(self.interval):
            try:
                self.scan()
            except Exception:  # never the end of the thread: the next pass tries again
                log.exception("watched folder %s", self.folder)
