"""A MAVSDK MissionRaw plugin without any network: MAVSDK 4.x (native binding, no
mavsdk_server) takes a ``raw://`` connection fed by hand; one HEARTBEAT from a pretend ArduSub
makes a System appear, and the importers are local file parsers on its MissionRaw plugin."""

import time

import pytest


@pytest.fixture(scope="session")
def mission_raw():
    mavsdk = pytest.importorskip("mavsdk")
    from mavsdk.plugins.mission_raw import MissionRaw
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(
        mavsdk.ComponentType.GROUND_STATION))
    assert sdk.add_any_connection("raw://") == mavsdk.ConnectionResult.SUCCESS

    class _Sink:
        def write(self, data):
            pass

    mav = mavlink.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_SUBMARINE,
                                           mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                           mavlink.MAV_STATE_STANDBY, 3)
    deadline = time.monotonic() + 5
    while not sdk.system_count() and time.monotonic() < deadline:
        sdk.pass_received_raw_bytes(bytes(hb.pack(mav)))
        time.sleep(0.05)
    systems = sdk.get_systems()
    assert systems, "MAVSDK saw no system after the HEARTBEAT"
    plugin = MissionRaw(systems[0])
    yield plugin
    sdk.destroy()
