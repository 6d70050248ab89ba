"""A watched folder of GeoJSON obstacle files.

Every ``*.geojson`` file in the folder is an obstacle layer named by its file: a new or changed
file replaces that layer's obstacles, a deleted file removes them. A file that does not parse is
reported and its previous obstacles are kept. Polling (every ``interval`` s, on modification time
and size) needs no extra dependency and works on network file systems, where inotify does not.
"""

from __future__ import annotations

from pathlib import Path

from gbnn_mission.errors import InputError
from gbnn_mission.service.obstacles import parse_layer


class FolderWatcher:
    def __init__(self, service, folder: Path, interval: float):
        self.service, self.folder, self.interval = service, Path(folder), interval
        self.seen: dict[str, tuple[float, int]] = {}

    def scan(self) -> None:
        """One pass over the folder (also called by tests)."""
        try:
            files = {p.name: p for p in self.folder.glob("*.geojson") if p.is_file()}
        except OSError as err:
            self.service.event("watch-error", f"{self.folder}: {err}")
            return
        for name, p in sorted(files.items()):
            try:
                st = p.stat()
            except OSError:
                continue
            sig = (st.st_mtime, st.st_size)
            if self.seen.get(name) == sig:
                continue
            self.seen[name] = sig
            source = f"folder:{name}"
            try:
                layer = parse_layer(p.read_text(encoding="utf-8"), source=source,
                                    default_clearance=self.service.cfg.service.obstacle_clearance_m)
            except (InputError, OSError, UnicodeDecodeError) as err:
                self.service.event("watch-error", f"{name}: {err}; its previous obstacles are kept")
                continue
            stem = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in Path(name).stem)
            layer = [type(o)(f"{stem}.{o.id}"[:64], o.geometry, o.clearance_m, o.source, o.label) for o in layer]
            self.service.replace_source(source, layer)
        for name in [n for n in self.seen if n not in files]:
            del self.seen[name]
            self.service.replace_source(f"folder:{name}", [])

    def run(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        while not self.service._stop.wait(self.interval):
            self.scan()
