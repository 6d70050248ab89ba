"""Pictures of grid plans: the path on the map (like the paper's Fig. 6) and the activity landscape
(like Fig. 4b). Uses matplotlib's Agg backend: no display needed."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gbnn_mission.errors import ExportError  # noqa: E402

_KIND_STYLE = {
    "rule": dict(color="tab:blue", lw=1.6, label="coverage (Eq. 5)"),
    "template": dict(color="tab:green", lw=1.6, label="template (Fig. 3)"),
    "landscape": dict(color="tab:red", lw=1.6, ls="--", label="deadlock escape (landscape)"),
    "geodesic": dict(color="tab:purple", lw=1.6, ls=":", label="deadlock escape (geodesic)"),
    "extension": dict(color="tab:olive", lw=1.6, label="lane extension (lanes sweep)"),
}


def _save(fig, path) -> Path:
    path = Path(path)
    try:
        fig.savefig(path, dpi=110, bbox_inches="tight")
    except OSError as err:
        raise ExportError(f"{path}: cannot write picture ({err.strerror})") from err
    finally:
        plt.close(fig)
    return path


def plot_path(result, path, *, title: str = "") -> Path:
    """Map, path (moves coloured by how they were chosen), start S and finish F."""
    free = result.free
    h, w = free.shape
    size = max(4.0, min(14.0, 0.25 * max(w, h)))
    fig, ax = plt.subplots(figsize=(size * w / max(w, h) + 1.5, size * h / max(w, h) + 1))
    img = np.where(free, 1.0, 0.0)
    img[result.unreachable] = 0.6
    ax.imshow(img, origin="lower", cmap="gray", vmin=0, vmax=1, extent=(-0.5, w - 0.5, -0.5, h - 0.5))
    pts = result.path
    seen = set()
    for i, kind in enumerate(result.kinds):
        st = dict(_KIND_STYLE[kind])
        lab = st.pop("label")
        ax.plot(pts[i:i + 2, 0], pts[i:i + 2, 1], label=lab if kind not in seen else None, **st)
        seen.add(kind)
    ax.plot(*pts[0], marker="o", color="gold", mec="k", ms=9, label="start S", ls="none")
    ax.plot(*pts[-1], marker="s", color="tab:orange", mec="k", ms=9, label="finish F", ls="none")
    m = result.metrics()
    ax.set_title(f"{title}\n{m['total_steps']} steps, overlap {100 * m['overlap_rate']:.2f}%, "
                 f"{m['deadlocks']} deadlocks, coverage {100 * m['coverage_rate']:.1f}%", fontsize=9)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(-0.5, h - 0.5)
    ax.set_aspect("equal")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=8)
    return _save(fig, path)


def plot_activity(result, path, *, title: str = "") -> Path:
    """The activity landscape as a 3-D surface (cells x, y; activity in [-1, 1])."""
    if result.activity is None:
        raise ExportError(f"{path}: this planner keeps no activity landscape to draw")
    act = result.activity
    h, w = act.shape
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    X, Y = np.meshgrid(np.arange(w), np.arange(h))
    ax.plot_surface(X, Y, act, cmap="viridis", linewidth=0, antialiased=False, vmin=-1, vmax=1)
    ax.set_zlim(-1, 1)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("activity")
    ax.set_title(f"{title}: activity after {result.activity_step} moves", fontsize=9)
    return _save(fig, path)
