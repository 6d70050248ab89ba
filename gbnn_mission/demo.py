"""``make demo``: the whole chain on the bundled examples, and where the files are.

1. plan-grid on the bundled grid map (report, path picture, activity landscape);
2. plan the bundled harbour survey (Hobart, UTM 55S) and export it: .waypoints, .plan, GeoJSON,
   KML, report, PNG and offline HTML;
3. start the bundled mock ArduSub on 127.0.0.1 (home at the launch point), upload the .plan with
   MAVSDK, verify it by read-back, start it (arm, AUTO, item 1), watch it sail for a moment,
   print the vehicle's status, and stop the mock.
"""

from __future__ import annotations

import argparse
import json
import time
from importlib import resources
from pathlib import Path

from gbnn_mission.cli import main as cli_main


def example_path(name: str) -> Path:
    """Path of a bundled example file (gbnn_mission/examples/NAME)."""
    return Path(str(resources.files("gbnn_mission") / "examples" / name))


def _run(argv: list[str]) -> None:
    print(f"\n$ gbnn-mission {' '.join(argv)}", flush=True)
    rc = cli_main(argv)
    if rc:
        raise SystemExit(rc)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="run the bundled gbnn-mission example end to end")
    ap.add_argument("--out", default="demo-output", help="folder for the demo's files")
    ap.add_argument("--sail-seconds", type=float, default=3.0, help="how long to watch the mock sail")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    _run(["plan-grid", str(example_path("paper-like-30.map")), "--report", str(out / "grid-report.json"),
          "--png", str(out / "grid-path.png"), "--activity-png", str(out / "grid-activity.png")])

    stem = out / "harbour"
    _run(["plan", str(example_path("harbour.survey.geojson")), "--obstacles",
          str(example_path("harbour.obstacles.geojson")), "--clearance", "2", "--cell-size", "10",
          "--depth", "3", "--speed", "1", "--end", "surface",
          "--out", f"{stem}.waypoints", f"{stem}.plan", f"{stem}.geojson", f"{stem}.kml",
          "--report", f"{stem}.report.json", "--png", f"{stem}.png", "--html", f"{stem}.html"])
    report = json.loads(Path(f"{stem}.report.json").read_text())
    launch = (report["launch"]["lat"], report["launch"]["lon"])

    from gbnn_mission.export import read_mission
    from gbnn_mission.transport import connect
    from sitl.mock_vehicle import MockVehicle

    plan_file = f"{stem}.plan" if report["mission_parts"] == 1 else f"{stem}.part1.plan"
    mission = read_mission(plan_file)
    with MockVehicle(home=(*launch, 0.0), speedup=10.0) as vehicle:
        print(f"\nmock ArduSub on {vehicle.url} (home {launch[0]:.6f}, {launch[1]:.6f}, speed-up 10)")
        # one link for upload, start and watching: its heartbeat keeps the GCS failsafe quiet
        with connect(vehicle.url, "mavsdk", heartbeat_hz=5.0) as link:
            t0 = time.monotonic()
            on_vehicle = link.upload(mission)
            print(f"uploaded {plan_file} with MAVSDK: {len(on_vehicle)} items (home + {len(on_vehicle) - 1}), "
                  f"verified item by item by read-back, in {time.monotonic() - t0:.2f} s")
            link.start()
            time.sleep(args.sail_seconds)
            st = link.status()
            print(f"vehicle: {'armed' if st.armed else 'disarmed'}, mode {st.mode_name}, at {st.lat:.7f}, "
                  f"{st.lon:.7f}, z {st.z:.2f} m; sailing item {st.mission_seq} of {st.mission_total}; "
                  f"reached so far: {link.reached()}")
        print("mock vehicle stopped")

    print("\nDemo files:")
    for f in sorted(out.iterdir()):
        print(f"  {f.resolve()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
