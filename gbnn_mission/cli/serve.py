"""``gbnn-mission serve --config FILE.toml``: the replanning service on a live vehicle."""

from __future__ import annotations

import argparse
import signal
import threading


def register(sub) -> None:
    p = sub.add_parser("serve", help="fly a survey and replan it when obstacles appear (HTTP API)",
                       description="Connect to the vehicle, plan and upload the survey, start it, and "
                                   "replan from where the vehicle is whenever obstacles change. With "
                                   "[[vehicle]] entries in the config the survey is shared by the fleet "
                                   "and re-divided when a vehicle drops out.")
    p.add_argument("--config", required=True, metavar="FILE.toml", help="service configuration (see configs/)")
    p.add_argument("--exit-when-done", action="store_true", help="stop once nothing reachable is left to cover")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gbnn_mission.service.config import ServiceConfig
    from gbnn_mission.service.runner import Service

    cfg = ServiceConfig.from_file(args.config)
    service = Service(cfg)  # one [vehicle] or [[vehicle]] entries: the same service
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        service.start()
        sv = cfg.service
        print(f"gbnn-mission serve: survey {service.survey.name}, {int(service.base_free.sum())} navigable cells; "
              f"API and live map on {sv.scheme}://{sv.host}:{service.api_port}/ ; state in {sv.state_dir}", flush=True)
        if not sv.loopback and sv.tls_cert is None:
            print(f"gbnn-mission serve: warning: {sv.host} is not loopback and there is no service.tls_cert: "
                  "the token and the survey travel in clear (docs/service-api.md, TLS)", flush=True)
        while not stop.wait(0.5):
            if args.exit_when_done and service.state == "done":
                break
    except KeyboardInterrupt:
        pass
    finally:
        service.stop()
    st = service.status()
    if st["navigable_cells"] == 0:  # obstacles take every cell: say so, not "100 %"
        print(f"gbnn-mission serve: {st['state']}, no navigable cell left (obstacles cover the whole survey); "
              f"{100 * st['coverage_rate']:.1f}% of the survey covered, mission v{st['mission_version']}")
    else:
        print(f"gbnn-mission serve: {st['state']}, coverage {100 * st['coverage_rate']:.1f}% "
              f"({st['covered_cells']}/{st['reachable_cells']} cells), mission v{st['mission_version']}")
    for v in st.get("vehicles", ()):
        print(f"  {v['name']}: {v['state']}, mission v{v['mission_version']}, {v['swept_cells']} cells "
              f"tracked{', dropped out: ' + v['dropped'] if v['dropped'] else ''}")
    return 0
