"""What the mock vehicle does with each message it receives, and the messages it streams.

Commands are answered as ArduSub answers them: COMMAND_ACK for COMMAND_LONG/INT (and for the
SET_MODE message, acknowledged under its message id), none for MISSION_SET_CURRENT.
"""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

F = mavlink
CAPABILITIES = (F.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | F.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | F.MAV_PROTOCOL_CAPABILITY_MISSION_INT | F.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | F.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT | F.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | F.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | F.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
FLIGHT_SW_VERSION = (4 << 24) | (7 << 16) | (0 << 8) | F.FIRMWARE_VERSION_TYPE_DEV


#: ArduSub's SYSID_MYGCS default: the ground station whose HEARTBEATs the GCS failsafe counts
MYGCS_SYSID = 255


def handle(v, key, msg) -> None:
    """Dispatch one received message (called under the vehicle's lock, in its loop)."""
    t = msg.get_type()
    p = v.protocol
    if t == "HEARTBEAT":
        # ArduSub's GCS failsafe counts only the HEARTBEATs of SYSID_MYGCS (255 by default):
        # another ground station's (e.g. sysid 245, MAVSDK's default) does not keep it quiet
        if msg.type == F.MAV_TYPE_GCS and msg.get_srcSystem() == MYGCS_SYSID:
            v._last_gcs_hb = max(v.sim_time, v.message_time)
            v._last_gcs_hb_wall = time.monotonic()
    elif t in ("COMMAND_LONG", "COMMAND_INT"):
        _command(v, key, msg)
    elif t == "SET_MODE":
        result = _set_mode(v, msg.custom_mode) if msg.base_mode & F.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else F.MAV_RESULT_DENIED
        v.link.send(F.MAVLink_command_ack_message(F.MAVLINK_MSG_ID_SET_MODE, result, 0, 0,
                                                  msg.get_srcSystem(), msg.get_srcComponent()), key)
    elif t == "MISSION_SET_CURRENT":
        if 1 <= msg.seq < len(p.items):  # an invalid seq is silently ignored
            _retarget(v, msg.seq, reset=False)
    elif t == "MISSION_COUNT":
        p.on_count(key, msg)
    elif t == "MISSION_WRITE_PARTIAL_LIST":
        p.on_write_partial(key, msg)
    elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
        if t == "MISSION_ITEM":  # legacy float item: convert as ArduPilot does
            legacy = msg
            msg = F.MAVLink_mission_item_int_message(msg.target_system, msg.target_component, msg.seq, msg.frame,
                                                     msg.command, msg.current, msg.autocontinue, msg.param1,
                                                     msg.param2, msg.param3, msg.param4, int(round(msg.x * 1e7)),
                                                     int(round(msg.y * 1e7)), msg.z, msg.mission_type)
            msg._header = legacy._header  # keep the sender's system and component ids
        p.on_item(key, msg)
    elif t == "MISSION_REQUEST_LIST":
        p.on_request_list(key, msg)
    elif t == "MISSION_REQUEST_INT":
        p.on_request(key, msg, as_int=True)
    elif t == "MISSION_REQUEST":
        p.on_request(key, msg, as_int=False)
    elif t == "MISSION_CLEAR_ALL":
        p.on_clear_all(key, msg)
    elif t in ("PARAM_REQUEST_READ", "PARAM_REQUEST_LIST", "PARAM_SET"):
        v.params.handle(v.link, key, msg)


def _ack(v, key, msg, result: int) -> None:
    v.link.send(F.MAVLink_command_ack_message(msg.command, result, 0, 0, msg.get_srcSystem(),
                                              msg.get_srcComponent()), key)


def _command(v, key, msg) -> None:
    c = msg.command
    if c == F.MAV_CMD_COMPONENT_ARM_DISARM:
        if msg.param1 == 1.0:
            if v.arming_refusal:
                v._text(f"PreArm: {v.arming_refusal}")
                _ack(v, key, msg, F.MAV_RESULT_FAILED)
                return
            v.armed = True
        else:
            v.armed = False
        _ack(v, key, msg, F.MAV_RESULT_ACCEPTED)
    elif c == F.MAV_CMD_DO_SET_MODE:
        ok = int(msg.param1) & F.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        _ack(v, key, msg, _set_mode(v, int(msg.param2)) if ok else F.MAV_RESULT_DENIED)
    elif c == F.MAV_CMD_MISSION_START:
        if v.armed and _set_mode(v, F.SUB_MODE_AUTO) == F.MAV_RESULT_ACCEPTED:
            _ack(v, key, msg, F.MAV_RESULT_ACCEPTED)
        else:
            _ack(v, key, msg, F.MAV_RESULT_FAILED)
    elif c == F.MAV_CMD_DO_SET_MISSION_CURRENT:
        seq = int(msg.param1)
        if not 1 <= seq < len(v.protocol.items):
            _ack(v, key, msg, F.MAV_RESULT_DENIED)
            return
        _retarget(v, seq, reset=msg.param2 == 1.0)
        _ack(v, key, msg, F.MAV_RESULT_ACCEPTED)
    elif c == F.MAV_CMD_REQUEST_MESSAGE:
        name = {F.MAVLINK_MSG_ID_AUTOPILOT_VERSION: "AUTOPILOT_VERSION",
                F.MAVLINK_MSG_ID_HOME_POSITION: "HOME_POSITION",
                F.MAVLINK_MSG_ID_MISSION_CURRENT: "MISSION_CURRENT",
                F.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: "GLOBAL_POSITION_INT"}.get(int(msg.param1))
        _ack(v, key, msg, F.MAV_RESULT_ACCEPTED if name else F.MAV_RESULT_DENIED)
        if name:
            v.link.send(stream_message(v, name), key)
    elif c == F.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        _ack(v, key, msg, F.MAV_RESULT_ACCEPTED)
        v.link.send(stream_message(v, "AUTOPILOT_VERSION"), key)
    elif c == F.MAV_CMD_GET_HOME_POSITION:
        _ack(v, key, msg, F.MAV_RESULT_ACCEPTED)
        v.link.send(stream_message(v, "HOME_POSITION"), key)
    elif c == F.MAV_CMD_SET_MESSAGE_INTERVAL:
        _ack(v, key, msg, F.MAV_RESULT_ACCEPTED)  # streams keep their fixed rates
    else:
        _ack(v, key, msg, F.MAV_RESULT_UNSUPPORTED)


def _set_mode(v, mode: int) -> int:
    from sitl.mock_vehicle import MODES, NEEDS_POSITION

    if mode not in MODES:
        return F.MAV_RESULT_FAILED
    if mode in NEEDS_POSITION and not v.has_position():
        v._text(f"Flight mode change failed: {MODES[mode]} requires position")
        return F.MAV_RESULT_FAILED
    if mode == F.SUB_MODE_AUTO and len(v.protocol.items) < 2:
        v._text("Flight mode change failed: AUTO requires a mission")
        return F.MAV_RESULT_FAILED
    if mode == v.mode:
        return F.MAV_RESULT_ACCEPTED  # AUTO while in AUTO is accepted and does nothing
    v.mode = mode
    v.nav.guided_chase = False
    if mode == F.SUB_MODE_AUTO:
        v.nav.enter_auto(v.protocol.items, v.sim_time)
    return F.MAV_RESULT_ACCEPTED


def _retarget(v, seq: int, *, reset: bool) -> None:
    nav = v.nav
    if nav.state == F.MISSION_STATE_COMPLETE and not reset:
        nav.seq = seq  # after COMPLETE a set-current needs reset (param2 = 1) to run again
    else:
        if nav.state == F.MISSION_STATE_COMPLETE:
            nav.state = F.MISSION_STATE_NOT_STARTED
        in_auto = v.mode == F.SUB_MODE_AUTO
        nav.set_current(v.protocol.items, seq, v.sim_time, in_auto=in_auto)
        if v.mode == F.SUB_MODE_GUIDED:  # ArduSub then sails towards it, still in GUIDED
            nav.set_current(v.protocol.items, seq, v.sim_time, in_auto=True)
            nav.guided_chase = True
    v.link.send(stream_message(v, "MISSION_CURRENT"))


def stream_message(v, name: str):
    """Build one of the streamed (or requested) messages from the vehicle's state."""
    lat, lon = v.nav.latlon()
    hlat, hlon, halt = v.home
    if name == "HEARTBEAT":
        base = F.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | F.MAV_MODE_FLAG_STABILIZE_ENABLED
        if v.armed:
            base |= F.MAV_MODE_FLAG_SAFETY_ARMED
        return F.MAVLink_heartbeat_message(F.MAV_TYPE_SUBMARINE, F.MAV_AUTOPILOT_ARDUPILOTMEGA, base, v.mode,
                                           F.MAV_STATE_ACTIVE if v.armed else F.MAV_STATE_STANDBY, 3)
    if name == "GLOBAL_POSITION_INT":
        vx, vy, vz = v.nav.vel  # east, north, up -> NED cm/s
        return F.MAVLink_global_position_int_message(int(v.sim_time * 1000) & 0xFFFFFFFF, int(round(lat * 1e7)),
                                                     int(round(lon * 1e7)), int(round((halt + v.nav.z) * 1000)),
                                                     int(round(v.nav.z * 1000)), int(vy * 100), int(vx * 100),
                                                     int(-vz * 100), int(v.nav.heading_deg() * 100))
    if name == "MISSION_CURRENT":
        n = len(v.protocol.items)
        return F.MAVLink_mission_current_message(v.nav.seq, max(0, n - 1), v.nav.mission_state(n),
                                                 1 if v.mode == F.SUB_MODE_AUTO else 0)
    if name == "HOME_POSITION":
        return F.MAVLink_home_position_message(int(round(hlat * 1e7)), int(round(hlon * 1e7)), int(round(halt * 1000)),
                                               0, 0, 0, [1, 0, 0, 0], 0, 0, 0, int(v.sim_time * 1e6))
    if name == "AUTOPILOT_VERSION":
        return F.MAVLink_autopilot_version_message(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8,
                                                   [0] * 8, 0, 0, 0, [0] * 18)
    if name == "OBSTACLE_DISTANCE":
        s = v.sonar
        return F.MAVLink_obstacle_distance_message(int(v.sim_time * 1e6), F.MAV_DISTANCE_SENSOR_ULTRASOUND,
                                                   s.scan(v.nav.east, v.nav.north), s.increment_deg,
                                                   int(s.min_range_m * 100), int(s.max_range_m * 100),
                                                   float(s.increment_deg), 0.0, F.MAV_FRAME_GLOBAL)
    raise ValueError(f"no stream named {name!r}")
