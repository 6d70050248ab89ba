"""The service's state folder: what a restarted service needs to resume the same survey.

Layout (every file written atomically: a temporary file renamed into place)::

    state.json        survey fingerprint, mission version, counters
    covered.npy       cells the vehicle's track has passed over, bool [y, x]
    obstacles.geojson the dynamic obstacles (API, folder, sonar) with their ids and clearances
    missions/vN.json  every mission version handed to the vehicle (items and why)
    events.jsonl      one JSON object per event, appended
    track.jsonl       the vehicle's fixes (t, lon, lat, depth), appended
"""

from __future__ import annotations

import hashlib
import json
import os
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np

from gbnn_mission.errors import ServiceError


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)


def fingerprint(*parts: bytes | str) -> str:
    """A short hash identifying the survey the state belongs to."""
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode() if isinstance(p, str) else p)
        h.update(b"\0")
    return h.hexdigest()[:16]


#: events kept in memory for :meth:`StateStore.events` (the status re-read the whole file before)
RECENT_EVENTS = 5000


class StateStore:
    """Reads and writes the state folder of one survey."""

    def __init__(self, folder: Path, survey_fingerprint: str):
        self.folder = Path(folder)
        self.fp = survey_fingerprint
        self._events_lock = threading.Lock()
        try:
            (self.folder / "missions").mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ServiceError(f"state folder {self.folder}: cannot create ({err.strerror})") from err
        meta = self.folder / "state.json"
        if meta.exists():
            try:
                self.meta = json.loads(meta.read_text())
            except (OSError, json.JSONDecodeError) as err:
                raise ServiceError(f"{meta}: unreadable state ({err}); move the folder away to start afresh") from err
            if self.meta.get("survey") != self.fp:
                raise ServiceError(
                    f"state folder {self.folder} belongs to another survey or grid "
                    f"(fingerprint {self.meta.get('survey')} != {self.fp}); give service.state_dir "
                    "a new folder, or delete this one to start afresh")
            self.resumed = True
        else:
            self.meta = {"survey": self.fp, "mission_version": 0, "created": time.time()}
            self.resumed = False
            self.save_meta()
        old = self._read_events(RECENT_EVENTS + 1) if self.resumed else []
        #: the newest events; complete when the file holds no more than these
        self._recent: deque = deque(old[-RECENT_EVENTS:], maxlen=RECENT_EVENTS)
        self._recent_complete = len(old) <= RECENT_EVENTS

    # -- meta --------------------------------------------------------------------------------

    def save_meta(self, **update) -> None:
        self.meta.update(update)
        _atomic_write(self.folder / "state.json", json.dumps(self.meta, indent=1).encode())

    # -- covered cells -----------------------------------------------------------------------

    def load_covered(self, shape) -> np.ndarray | None:
        f = self.folder / "covered.npy"
        if not f.exists():
            return None
        arr = np.load(f, allow_pickle=False)
        if arr.shape != tuple(shape) or arr.dtype != bool:
            raise ServiceError(f"{f}: covered mask {arr.shape} does not fit the grid {tuple(shape)}")
        return arr

    def save_covered(self, covered: np.ndarray) -> None:
        import io
        buf = io.BytesIO()
        np.save(buf, covered.astype(bool), allow_pickle=False)
        _atomic_write(self.folder / "covered.npy", buf.getvalue())

    # -- obstacles ---------------------------------------------------------------------------

    def load_obstacles(self) -> dict | None:
        f = self.folder / "obstacles.geojson"
        return json.loads(f.read_text()) if f.exists() else None

    def save_obstacles(self, collection: dict) -> None:
        _atomic_write(self.folder / "obstacles.geojson", json.dumps(collection).encode())

    # -- missions, events, track -------------------------------------------------------------

    def save_mission(self, version: int, record: dict) -> Path:
        f = self.folder / "missions" / f"v{version}.json"
        _atomic_write(f, json.dumps(record).encode())
        self.save_meta(mission_version=version)
        return f

    def load_mission(self, version: int) -> dict | None:
        f = self.folder / "missions" / f"v{version}.json"
        return json.loads(f.read_text()) if f.exists() else None

    def append_event(self, event: dict) -> None:
        line = json.dumps(event) + "\n"
        with self._events_lock:
            with open(self.folder / "events.jsonl", "a") as f:
                f.write(line)
            if len(self._recent) == RECENT_EVENTS:
                self._recent_complete = False  # the oldest falls out of memory: the file has it
            self._recent.append(event)

    def events(self, limit: int = 200) -> list[dict]:
        """The last ``limit`` events, oldest first: from memory (the last :data:`RECENT_EVENTS`,
        what /api/status shows several times a second), else from the file."""
        with self._events_lock:
            if limit <= len(self._recent) or self._recent_complete:
                return list(self._recent)[-limit:] if limit > 0 else []
        return self._read_events(limit)

    def _read_events(self, limit: int) -> list[dict]:
        f = self.folder / "events.jsonl"
        if not f.exists():
            return []
        lines = f.read_text().splitlines()[-limit:]
        return [json.loads(line) for line in lines if line.strip()]

    def append_track(self, fixes: list[tuple[float, float, float, float]]) -> None:
        if fixes:
            with open(self.folder / "track.jsonl", "a") as f:
                f.writelines(json.dumps(list(p)) + "\n" for p in fixes)

    def load_track(self) -> list[list[float]]:
        f = self.folder / "track.jsonl"
        if not f.exists():
            return []
        out = []
        for line in f.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:  # a torn last line after a kill: the fix is lost, not the file
                continue
        return out
