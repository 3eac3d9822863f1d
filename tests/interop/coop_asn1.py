"""coop's JSON form <-> asn1tools values of codecs/asn1/coop.asn, written independently of
the Rust code from the module and docs/messages.md: field names, units, code names.

JSON carries SI units (metres, radians, seconds, m/s); the ASN.1 values carry the wire
integers (mm, 0.1 degree, ms, cm/s). Code-list values are names in JSON, or numbers for
codes without a name.
"""

import math

PDU = {"cam": "Cam", "denm": "Denm", "cpm": "Cpm", "mcm": "Mcm", "ack_mcm": "AckMcm"}
MESSAGE_ID = {"cam": 1, "denm": 2, "cpm": 3, "mcm": 4, "ack_mcm": 5}
BODY = {"cam": "cam", "denm": "denm", "cpm": "cpm", "mcm": "mcm", "ack_mcm": "ackMcm"}

CODES = {
    "station_type": {"unknown": 0, "pedestrian": 1, "iav": 2, "beacon": 3, "manual_vehicle": 4},
    "cause_code": {"traffic_condition": 1, "accident": 2, "obstacle": 10, "slow_via": 26,
                   "collision_risk": 97},
    "sub_cause_code": {"unavailable": 0, "longitudinal_collision_risk": 1,
                       "crossing_collision_risk": 2, "lateral_collision_risk": 3,
                       "involving_vulnerable_user": 4},
    "sensor_type": {"unknown": 0, "lidar": 1, "radar": 2, "camera": 3, "ultrasonic": 4},
    "confidence": {"unknown": 0, "low": 1, "medium": 2, "high": 3},
    "object_class": {"unknown": 0, "pedestrian": 1, "iav": 2, "object": 3},
    "direction": {"straight": 0, "left": 1, "right": 2, "u_turn": 3},
    "phase": {"request": 0, "crossing": 1, "cleared": 2, "cancelled": 3},
    "reason": {"unspecified": 0, "holding": 1, "higher_priority": 2, "crossing": 3,
               "outdated_request": 4},
}

# (wire steps per SI unit, min, max) of each scaled ASN.1 type.
MM = 1000.0
DECIDEG_PER_RAD = 1800.0 / math.pi
SCALED = {
    "Coordinate": (MM, -10_000_000, 10_000_000),
    "Altitude": (MM, -100_000, 100_000),
    "RelativeCoordinate": (MM, -200_000, 200_000),
    "Distance": (MM, 0, 1_000_000),
    "Speed": (100.0, -2000, 2000),
    "YawRate": (DECIDEG_PER_RAD, -3600, 3600),
    "Acceleration": (100.0, -2000, 2000),
    "ValidityDuration": (1.0, 0, 86_400),
    "Eta": (1000.0, 0, 65_535),
}
INTEGERS = {
    "StationId": (0, 2**32 - 1), "GenerationTime": (0, 65_535), "Timestamp": (0, 2**64 - 1),
    "SequenceNumber": (0, 65_535), "TrackId": (0, 65_535), "IntersectionId": (0, 65_535),
    "EntryArm": (0, 255), "RequestId": (0, 65_535), "TaskPriority": (0, 255),
    "Urgency": (0, 255), "InformationQuality": (0, 7), "Heading": (0, 3599), "Code": (0, 255),
}


def _round(value):
    """Round half away from zero, as Rust's f64::round."""
    return int(math.copysign(math.floor(abs(value) + 0.5), value))


def to_wire(asn_type, si):
    steps, low, high = SCALED[asn_type]
    raw = _round(si * steps)
    if not low <= raw <= high:
        raise ValueError(f"{asn_type} {si} out of range")
    return raw


def to_si(asn_type, raw):
    return raw / SCALED[asn_type][0]


def heading_to_wire(radians):
    return _round(math.fmod(math.fmod(radians, math.tau) + math.tau, math.tau) * DECIDEG_PER_RAD) % 3600


def heading_to_si(raw):
    return raw / DECIDEG_PER_RAD


def code_to_wire(field, value):
    if isinstance(value, str):
        return CODES[field][value]
    return value


def code_to_json(field, code):
    for name, number in CODES[field].items():
        if number == code:
            return name
    return code


# ------------------------------------------------------------------ JSON -> ASN.1

def _position(p):
    value = {"x": to_wire("Coordinate", p["x"]), "y": to_wire("Coordinate", p["y"])}
    if p.get("z") is not None:
        value["z"] = to_wire("Altitude", p["z"])
    return value


def _basic(m):
    return {"stationType": code_to_wire("station_type", m["station_type"]),
            "currentPosition": _position(m["current_position"])}


def _maneuver(m):
    return {"idIntersection": m["id_intersection"],
            "direction": code_to_wire("direction", m["direction"]),
            "entryArm": m["entry_arm"]}


def to_asn1(message):
    """(PDU type name, asn1tools value) of a message in coop's JSON form."""
    kind = message["type"]
    header = {"protocolVersion": 1, "messageId": MESSAGE_ID[kind], "stationId": message["station_id"]}
    if kind == "cam":
        body = {"generationTime": message["generation_time"], "basicContainer": _basic(message)}
        if message.get("motion") is not None:
            mo = message["motion"]
            body["motionContainer"] = {
                "heading": heading_to_wire(mo["heading"]),
                "speed": to_wire("Speed", mo["speed"]),
                "yawRate": to_wire("YawRate", mo["yaw_rate"]),
                "longitudinalAcceleration": to_wire("Acceleration", mo["longitudinal_acceleration"]),
            }
    elif kind == "denm":
        mt = message["message_type"]
        mc = message["management_container"]
        sc = message["situation_container"]
        management = {
            "stationType": code_to_wire("station_type", mc["station_type"]),
            "detectionTime": mc["detection_time"],
            "distance": to_wire("Distance", mc["distance"]),
            "validityDuration": to_wire("ValidityDuration", mc["validity_duration"]),
            "actionId": {"originatingStationId": mc["action_id"]["originating_station_id"],
                         "sequenceNumber": mc["action_id"]["sequence_number"]},
            "eventPosition": _position(mc["event_position"]),
        }
        if isinstance(mt, dict):
            management["termination"] = {"cancellation": "isCancellation",
                                         "negation": "isNegation"}[mt["terminate"]]
            mt = "terminate"
        body = {"messageType": mt, "management": management,
                "situation": {"causeCode": code_to_wire("cause_code", sc["cause_code"]),
                              "subCauseCode": code_to_wire("sub_cause_code", sc["sub_cause_code"]),
                              "informationQuality": sc["information_quality"]}}
    elif kind == "cpm":
        si = message["sensor_information"]
        body = {"generationTime": message["generation_time"], "basicContainer": _basic(message),
                "sensorInformation": {"sensorType": code_to_wire("sensor_type", si["sensor_type"]),
                                      "confidence": code_to_wire("confidence", si["confidence"])},
                "perceivedObjects": [{
                    "trackId": o["track_id"],
                    "objectClass": code_to_wire("object_class", o["object_class"]),
                    "distance": to_wire("Distance", o["distance"]),
                    "acceleration": to_wire("Acceleration", o["acceleration"]),
                    "yawAngle": heading_to_wire(o["yaw_angle"]),
                    "relativePosition": {"dx": to_wire("RelativeCoordinate", o["relative_position"]["dx"]),
                                         "dy": to_wire("RelativeCoordinate", o["relative_position"]["dy"])},
                } for o in message["perceived_objects"]]}
    elif kind == "mcm":
        body = {"generationTime": message["generation_time"], "basicContainer": _basic(message),
                "maneuver": _maneuver(message["maneuver"]), "requestId": message["request_id"],
                "phase": code_to_wire("phase", message["phase"]),
                "eta": to_wire("Eta", message["eta"]), "taskPriority": message["task_priority"],
                "urgency": message["urgency"]}
    elif kind == "ack_mcm":
        d = message["destinater"]
        body = {"generationTime": message["generation_time"], "basicContainer": _basic(message),
                "destinater": {"stationType": code_to_wire("station_type", d["station_type"]),
                               "stationId": d["station_id"]},
                "maneuver": _maneuver(message["maneuver"]),
                "ackMcmResponse": message["ack_mcm_response"], "requestId": message["request_id"]}
        if message.get("reason") is not None:
            body["reason"] = code_to_wire("reason", message["reason"])
    else:
        raise ValueError(f"unknown message type {kind!r}")
    return PDU[kind], {"header": header, BODY[kind]: body}


# ------------------------------------------------------------------ ASN.1 -> JSON

def _position_json(v):
    p = {"x": to_si("Coordinate", v["x"]), "y": to_si("Coordinate", v["y"])}
    if "z" in v:
        p["z"] = to_si("Altitude", v["z"])
    return p


def _maneuver_json(v):
    return {"id_intersection": v["idIntersection"],
            "direction": code_to_json("direction", v["direction"]), "entry_arm": v["entryArm"]}


def from_asn1(pdu, value):
    """coop's JSON form of an asn1tools value (extension additions are not carried)."""
    kind = {v: k for k, v in PDU.items()}[pdu]
    body = value[BODY[kind]]
    m = {"type": kind, "station_id": value["header"]["stationId"]}
    if kind != "denm":
        m["generation_time"] = body["generationTime"]
        basic = body["basicContainer"]
        m["station_type"] = code_to_json("station_type", basic["stationType"])
        m["current_position"] = _position_json(basic["currentPosition"])
    if kind == "cam":
        if "motionContainer" in body:
            mo = body["motionContainer"]
            m["motion"] = {"heading": heading_to_si(mo["heading"]),
                           "speed": to_si("Speed", mo["speed"]),
                           "yaw_rate": to_si("YawRate", mo["yawRate"]),
                           "longitudinal_acceleration": to_si("Acceleration", mo["longitudinalAcceleration"])}
    elif kind == "denm":
        mg, st = body["management"], body["situation"]
        mt = body["messageType"]
        if mt == "terminate":
            mt = {"terminate": {"isCancellation": "cancellation", "isNegation": "negation"}[mg["termination"]]}
        m["message_type"] = mt
        m["management_container"] = {
            "station_type": code_to_json("station_type", mg["stationType"]),
            "detection_time": mg["detectionTime"],
            "distance": to_si("Distance", mg["distance"]),
            "validity_duration": to_si("ValidityDuration", mg["validityDuration"]),
            "action_id": {"originating_station_id": mg["actionId"]["originatingStationId"],
                          "sequence_number": mg["actionId"]["sequenceNumber"]},
            "event_position": _position_json(mg["eventPosition"]),
        }
        m["situation_container"] = {
            "cause_code": code_to_json("cause_code", st["causeCode"]),
            "sub_cause_code": code_to_json("sub_cause_code", st["subCauseCode"]),
            "information_quality": st["informationQuality"],
        }
    elif kind == "cpm":
        si = body["sensorInformation"]
        m["sensor_information"] = {"sensor_type": code_to_json("sensor_type", si["sensorType"]),
                                   "confidence": code_to_json("confidence", si["confidence"])}
        m["perceived_objects"] = [{
            "track_id": o["trackId"],
            "object_class": code_to_json("object_class", o["objectClass"]),
            "distance": to_si("Distance", o["distance"]),
            "acceleration": to_si("Acceleration", o["acceleration"]),
            "yaw_angle": heading_to_si(o["yawAngle"]),
            "relative_position": {"dx": to_si("RelativeCoordinate", o["relativePosition"]["dx"]),
                                  "dy": to_si("RelativeCoordinate", o["relativePosition"]["dy"])},
        } for o in body["perceivedObjects"]]
    elif kind == "mcm":
        m["maneuver"] = _maneuver_json(body["maneuver"])
        m["request_id"] = body["requestId"]
        m["phase"] = code_to_json("phase", body["phase"])
        m["eta"] = to_si("Eta", body["eta"])
        m["task_priority"] = body["taskPriority"]
        m["urgency"] = body["urgency"]
    elif kind == "ack_mcm":
        d = body["destinater"]
        m["destinater"] = {"station_type": code_to_json("station_type", d["stationType"]),
                           "station_id": d["stationId"]}
        m["maneuver"] = _maneuver_json(body["maneuver"])
        m["ack_mcm_response"] = body["ackMcmResponse"]
        m["request_id"] = body["requestId"]
        if "reason" in body:
            m["reason"] = code_to_json("reason", body["reason"])
    return m


# ------------------------------------------------------------------ random values

def _int(rng, low, high):
    """Mostly uniform, often an end of the range: the values encoders get wrong."""
    roll = rng.random()
    if roll < 0.15:
        return low
    if roll < 0.30:
        return high
    return rng.randint(low, high)


def _scaled(rng, asn_type):
    return _int(rng, *SCALED[asn_type][1:])


def _code(rng):
    # Half the time a value beyond every name: it must survive as a number.
    return rng.randint(0, 8) if rng.random() < 0.5 else rng.randint(0, 255)


def _random_position(rng):
    p = {"x": _scaled(rng, "Coordinate"), "y": _scaled(rng, "Coordinate")}
    if rng.random() < 0.5:
        p["z"] = _scaled(rng, "Altitude")
    return p


def _random_basic(rng):
    return {"stationType": _code(rng), "currentPosition": _random_position(rng)}


def _random_maneuver(rng):
    return {"idIntersection": _int(rng, 0, 65_535), "direction": _code(rng), "entryArm": _int(rng, 0, 255)}


def random_value(pdu, rng):
    """A random valid asn1tools value of a PDU of the module."""
    kind = {v: k for k, v in PDU.items()}[pdu]
    header = {"protocolVersion": 1, "messageId": MESSAGE_ID[kind], "stationId": _int(rng, 0, 2**32 - 1)}
    gen = _int(rng, 0, 65_535)
    if kind == "cam":
        body = {"generationTime": gen, "basicContainer": _random_basic(rng)}
        if rng.random() < 0.6:
            body["motionContainer"] = {"heading": _int(rng, 0, 3599), "speed": _scaled(rng, "Speed"),
                                       "yawRate": _scaled(rng, "YawRate"),
                                       "longitudinalAcceleration": _scaled(rng, "Acceleration")}
    elif kind == "denm":
        mt = rng.choice(["trigger", "update", "terminate"])
        management = {"stationType": _code(rng), "detectionTime": _int(rng, 0, 2**64 - 1),
                      "distance": _scaled(rng, "Distance"),
                      "validityDuration": _scaled(rng, "ValidityDuration"),
                      "actionId": {"originatingStationId": _int(rng, 0, 2**32 - 1),
                                   "sequenceNumber": _int(rng, 0, 65_535)},
                      "eventPosition": _random_position(rng)}
        if mt == "terminate":
            management["termination"] = rng.choice(["isCancellation", "isNegation"])
        body = {"messageType": mt, "management": management,
                "situation": {"causeCode": _code(rng), "subCauseCode": _code(rng),
                              "informationQuality": _int(rng, 0, 7)}}
    elif kind == "cpm":
        count = 128 if rng.random() < 0.05 else rng.randint(0, 6)
        body = {"generationTime": gen, "basicContainer": _random_basic(rng),
                "sensorInformation": {"sensorType": _code(rng), "confidence": _code(rng)},
                "perceivedObjects": [{
                    "trackId": _int(rng, 0, 65_535), "objectClass": _code(rng),
                    "distance": _scaled(rng, "Distance"), "acceleration": _scaled(rng, "Acceleration"),
                    "yawAngle": _int(rng, 0, 3599),
                    "relativePosition": {"dx": _scaled(rng, "RelativeCoordinate"),
                                         "dy": _scaled(rng, "RelativeCoordinate")},
                } for _ in range(count)]}
    elif kind == "mcm":
        body = {"generationTime": gen, "basicContainer": _random_basic(rng),
                "maneuver": _random_maneuver(rng), "requestId": _int(rng, 0, 65_535),
                "phase": _code(rng), "eta": _scaled(rng, "Eta"), "taskPriority": _int(rng, 0, 255),
                "urgency": _int(rng, 0, 255)}
    else:
        body = {"generationTime": gen, "basicContainer": _random_basic(rng),
                "destinater": {"stationType": _code(rng), "stationId": _int(rng, 0, 2**32 - 1)},
                "maneuver": _random_maneuver(rng), "ackMcmResponse": rng.random() < 0.5,
                "requestId": _int(rng, 0, 65_535)}
        if rng.random() < 0.5:
            body["reason"] = _code(rng)
    return {"header": header, BODY[kind]: body}
