"""The parameter protocol with a small, real parameter set: the values the simulated vehicle
flies with, under ArduPilot Copter's names and units, so that a ground station reads (and may
set) them as on ArduCopter.

PARAM_REQUEST_LIST -> PARAM_VALUE for each (index, count); PARAM_REQUEST_READ by name or
index; PARAM_SET of a known name applies the value and answers PARAM_VALUE (unknown names are
ignored, as ArduPilot does). Integers travel as their value in the float field (ArduPilot's
encoding for MAV_PARAM_TYPE_INT*).
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mav

REAL32, INT8, INT16, INT32 = (mav.MAV_PARAM_TYPE_REAL32, mav.MAV_PARAM_TYPE_INT8,
                              mav.MAV_PARAM_TYPE_INT16, mav.MAV_PARAM_TYPE_INT32)


@dataclass(frozen=True)
class Param:
    name: str
    type: int
    get: object  # () -> float
    set: object = None  # (float) -> None; None: read-only


def vehicle_params(ap) -> list[Param]:
    """The parameters of autopilot ``ap`` (an :class:`sitl.autopilot.Autopilot`), bound to its
    configuration: reading one reads what the vehicle flies with, setting one changes it."""
    cfg, gains = ap.config, ap.vehicle.gains

    def setter(obj, attr, scale=1.0):
        return lambda value: setattr(obj, attr, float(value) / scale)

    return [
        Param("SYSID_THISMAV", INT8, lambda: 1.0),
        Param("SYSID_MYGCS", INT16, lambda: 255.0),
        Param("WPNAV_SPEED", REAL32, lambda: gains.v_max * 100, setter(gains, "v_max", 100)),
        Param("WPNAV_SPEED_UP", REAL32, lambda: gains.v_up * 100, setter(gains, "v_up", 100)),
        Param("WPNAV_SPEED_DN", REAL32, lambda: gains.v_up * 100),
        Param("WPNAV_RADIUS", REAL32, lambda: cfg.acceptance_radius * 100,
              setter(cfg, "acceptance_radius", 100)),
        Param("RTL_ALT", INT32, lambda: cfg.rtl_alt * 100, setter(cfg, "rtl_alt", 100)),
        Param("FENCE_ENABLE", INT8, lambda: 0.0),
        Param("DISARM_DELAY", INT8, lambda: cfg.disarm_delay_s, setter(cfg, "disarm_delay_s")),
        Param("FS_GCS_ENABLE", INT8, lambda: 1.0 if cfg.failsafe == "rtl" else 0.0),
        Param("FS_GCS_TIMEOUT", REAL32, lambda: cfg.gcs_timeout_s,
              setter(cfg, "gcs_timeout_s")),
        Param("SIM_SPEEDUP", REAL32, lambda: cfg.speedup, setter(cfg, "speedup")),
    ]


class ParamServer:
    """Answers the parameter messages; ``send(msg)`` puts a message on the wire."""

    def __init__(self, params: list[Param], send) -> None:
        self.params = params
        self.by_name = {p.name: i for i, p in enumerate(params)}
        self.send = send

    def _value(self, index: int):
        p = self.params[index]
        return mav.MAVLink_param_value_message(p.name.encode(), float(p.get()), p.type,
                                               len(self.params), index)

    def on_request_list(self, msg) -> None:
        for i in range(len(self.params)):
            self.send(self._value(i))

    def on_request_read(self, msg) -> None:
        name = _name(msg.param_id)
        index = self.by_name.get(name) if msg.param_index < 0 else msg.param_index
        if index is not None and 0 <= index < len(self.params):
            self.send(self._value(index))

    def on_set(self, msg) -> None:
        index = self.by_name.get(_name(msg.param_id))
        if index is None:
            return
        p = self.params[index]
        if p.set is not None and msg.param_value == msg.param_value:
            p.set(msg.param_value)
        self.send(self._value(index))


def _name(param_id) -> str:
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", "ignore")
    return param_id.rstrip("\x00")
