"""The RC tank's hull controller over I2C, from Python.

>>> from hull_controller import Hull
>>> hull = Hull.virtual()          # or Hull(bus=1, address=0x08) on a Raspberry Pi
>>> hull.move(50)
>>> hull.battery().volts
12.01
>>> hull.status().cannon_ready
True

:class:`Hull` has a method per command and query of the protocol (and its extensions); the
results are frozen dataclasses, the failures the exceptions of :mod:`hull_controller.errors`.
The driver behind it is the Rust crate's (``hull_controller::driver``): it keeps the spec's
20 ms between transactions, frames and checks the PEC itself, and retries extension reads.

:meth:`Hull.virtual` runs the controller in this process on a simulated board with a
simulated clock: time passes only through the bus (each transaction its time on a 100 kHz
bus), the driver's waits (the 20 ms spacing) and :meth:`Hull.advance`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Dict, FrozenSet, Iterable, List, Optional, Tuple, Union

from . import _native
from .errors import (
    BusError,
    HullError,
    InvalidArgument,
    NotReadyError,
    PecError,
    ProtocolError,
    RejectedError,
    UnexpectedResponseError,
    UnsupportedError,
)

__all__ = [
    "Hull",
    "Status",
    "Battery",
    "Position",
    "Gps",
    "GpsPrecise",
    "Sensors",
    "Telemetry",
    "Version",
    "Counters",
    "Options",
    "HullError",
    "BusError",
    "ProtocolError",
    "PecError",
    "NotReadyError",
    "UnsupportedError",
    "RejectedError",
    "UnexpectedResponseError",
    "InvalidArgument",
    "TELEMETRY_FIELDS",
]

#: The telemetry fields :meth:`Hull.telemetry` can select.
TELEMETRY_FIELDS = (
    "status",
    "battery",
    "battery-status",
    "position",
    "tracks",
    "turret",
    "gps",
    "last-error",
    "uptime",
    "cannon",
)


@dataclass(frozen=True)
class Status:
    """The status byte (0xF0)."""

    raw: int
    #: The names of the set bits: CANNON_READY, LASER_ON, IR_ON, FRONT_LIGHT_ON,
    #: REAR_LIGHT_ON, BATTERY_RELAY, ERROR_STATE, EMERGENCY_STOP.
    flags: FrozenSet[str]

    @property
    def cannon_ready(self) -> bool:
        return "CANNON_READY" in self.flags

    @property
    def laser_on(self) -> bool:
        return "LASER_ON" in self.flags

    @property
    def ir_on(self) -> bool:
        return "IR_ON" in self.flags

    @property
    def front_light_on(self) -> bool:
        return "FRONT_LIGHT_ON" in self.flags

    @property
    def rear_light_on(self) -> bool:
        return "REAR_LIGHT_ON" in self.flags

    @property
    def battery_relay(self) -> bool:
        return "BATTERY_RELAY" in self.flags

    @property
    def error(self) -> bool:
        return "ERROR_STATE" in self.flags

    @property
    def emergency_stop(self) -> bool:
        return "EMERGENCY_STOP" in self.flags

    @staticmethod
    def _of(j: Dict[str, Any]) -> "Status":
        return Status(raw=j["raw"], flags=frozenset(j["flags"]))


@dataclass(frozen=True)
class Battery:
    """Battery (0xE0)."""

    centivolts: int
    #: Unknown, NiMh, LiPo2S, LiPo3S.
    kind: str
    relay: bool
    #: Ok, Low, Fault, NoReading.
    status: str

    @property
    def volts(self) -> float:
        return self.centivolts / 100


@dataclass(frozen=True)
class Position:
    """Position (0xE1)."""

    x: int
    y: int


@dataclass(frozen=True)
class Gps:
    """GPS (0xE3): latitude and longitude in 0.01°, altitude in m."""

    lat_centideg: int
    lon_centideg: int
    alt_m: int
    #: None, Fix2D, Fix3D.
    fix: str
    satellites: int

    @property
    def lat(self) -> float:
        return self.lat_centideg / 100

    @property
    def lon(self) -> float:
        return self.lon_centideg / 100


@dataclass(frozen=True)
class GpsPrecise:
    """Precise GPS (0xE4): latitude and longitude in 1e-7°, altitude in mm."""

    lat_e7: int
    lon_e7: int
    alt_mm: int
    fix: str
    satellites: int


@dataclass(frozen=True)
class Sensors:
    """All sensors in one read (0xEF)."""

    status: Status
    battery_centivolts: int
    battery_status: str
    position: Position
    left: int
    right: int
    rotate: int
    elevate: int
    fix: str
    satellites: int
    last_error: int
    sequence: int


@dataclass(frozen=True)
class Telemetry:
    """A telemetry set (0xE5): the fields not selected are ``None``."""

    #: The fields the response carries (STATUS, BATTERY_CV, BATTERY_STATUS, POSITION,
    #: TRACKS, TURRET, GPS_FIX, LAST_ERROR, UPTIME, CANNON).
    fields: FrozenSet[str]
    status: Optional[Status] = None
    battery_centivolts: Optional[int] = None
    battery_status: Optional[str] = None
    position: Optional[Position] = None
    #: Left, right track speed in %.
    tracks: Optional[Tuple[int, int]] = None
    #: Rotate, elevate speed in %.
    turret: Optional[Tuple[int, int]] = None
    #: Fix and satellites.
    gps: Optional[Tuple[str, int]] = None
    last_error: Optional[int] = None
    uptime_ms: Optional[int] = None
    cannon_ready: Optional[bool] = None


@dataclass(frozen=True)
class Version:
    """Firmware and capabilities (0xF2)."""

    firmware: str
    protocol: int
    capabilities_raw: int
    #: PEC, PARAMS_16, GPS_PRECISE, TELEMETRY, DIAGNOSTICS_ASCII, COUNTERS, OPTIONS,
    #: LINK_LOSS, ARMING.
    capabilities: FrozenSet[str]


@dataclass(frozen=True)
class Counters:
    """Counters (0xF3)."""

    uptime_ms: int
    frames: int
    rejected_unknown_code: int
    rejected_wrong_length: int
    rejected_out_of_range: int
    rejected_pec: int
    ignored_in_estop: int
    fire_ignored: int
    bus_timeouts: int
    link_losses: int
    refused: int
    reset_cause: int
    #: power-on, external, brown-out, watchdog, unknown.
    reset_cause_name: str
    watchdog_resets: int


@dataclass(frozen=True)
class Options:
    """Options (0xF4)."""

    pec_required: bool
    #: 0: off.
    link_timeout_ms: int
    arming_required: bool
    armed: bool
    link_lost: bool


def _pct(value: Union[int, float], fine: bool) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidArgument(f"a speed is a number, not {value!r}", cause="invalid_input", exit_code=2)
    if fine:
        centi = round(value * 100)
        if abs(value * 100 - centi) > 1e-6:
            raise InvalidArgument(
                f"{value} has more than two decimals (0.01 % steps)",
                cause="invalid_input",
                exit_code=2,
            )
        return f"{centi / 100:.2f}"
    if isinstance(value, float):
        if not value.is_integer():
            raise InvalidArgument(
                f"{value} % has decimals: the 8-bit command takes whole percent (fine=True "
                "for the 16-bit one)",
                cause="invalid_input",
                exit_code=2,
            )
        value = int(value)
    return str(value)


def _on_off(on: bool) -> str:
    return "on" if on else "off"


class Hull:
    """The hull controller at ``address`` on I2C bus ``bus`` (``1``: ``/dev/i2c-1``; a path
    works too), with SMBus PEC on every frame if ``pec``.

    Raises :class:`BusError` when the bus cannot be opened (with a hint: I2C not enabled,
    no permission).
    """

    def __init__(
        self,
        bus: Union[int, str] = 1,
        address: int = 0x08,
        pec: bool = False,
        *,
        _native_hull: Optional[Any] = None,
    ) -> None:
        if _native_hull is not None:
            self._n = _native_hull
            return
        _check_address(address)
        path = f"/dev/i2c-{bus}" if isinstance(bus, int) else str(bus)
        self._n = _native.NativeHull.open(path, address, bool(pec))

    @classmethod
    def virtual(cls, address: int = 0x08, pec: bool = False) -> "Hull":
        """A fresh simulated controller in this process, powered on at 0 ms, with a healthy
        12.01 V battery, no position source and no GPS receiver. Another ``address`` than
        0x08 is not acknowledged (:class:`BusError`), as on a real bus."""
        _check_address(address)
        return cls(_native_hull=_native.NativeHull.virtual_hull(address, bool(pec)))

    # ---- plumbing -------------------------------------------------------------------

    def _run(self, *argv: str) -> List[Dict[str, Any]]:
        return [json.loads(line) for line in self._n.run(list(argv))]

    def _one(self, *argv: str) -> Dict[str, Any]:
        return self._run(*argv)[-1]

    # ---- the virtual hull -------------------------------------------------------------

    @property
    def is_virtual(self) -> bool:
        """True for :meth:`Hull.virtual`."""
        return self._n.is_virtual()

    def advance(self, ms: int) -> None:
        """Virtual hull: let ``ms`` milliseconds of simulated time pass (the controller's
        main loop runs every millisecond)."""
        if ms < 0:
            raise InvalidArgument("time does not go back", cause="invalid_input", exit_code=2)
        self._n.advance(int(ms))

    @property
    def now_ms(self) -> int:
        """Virtual hull: the simulated time since power-on, in ms."""
        return self._n.now_ms()

    def board(self) -> Dict[str, Any]:
        """Virtual hull: the simulated board: ``duty`` (left, right, rotate, elevate: signed
        PWM duty -255..255), ``outputs`` (laser, ir, cannon, front, rear, relay: bool),
        ``battery_raw``, ``watchdog_feeds``."""
        return json.loads(self._n.board())

    def set_battery_raw(self, raw: int) -> None:
        """Virtual hull: the battery ADC reads ``raw`` (0..=1023) from now on."""
        self._n.set_battery_raw(raw)

    def set_position(self, x: Optional[int], y: Optional[int] = None) -> None:
        """Virtual hull: the position source reports ``x, y`` (``None``: no source)."""
        self._n.set_position(None if x is None else (x, y))

    def set_gps(self, lat_centideg: int, lon_centideg: int, alt_m: int, fix: int, satellites: int) -> None:
        """Virtual hull: the GPS reports these, in 0xE3's units (fix 0..=2)."""
        self._n.set_gps((lat_centideg, lon_centideg, alt_m, fix, satellites))

    # ---- commands ---------------------------------------------------------------------

    def _motion(self, name: str, percent: Union[int, float], fine: bool, failsafe_ms: Optional[int]) -> None:
        argv = [name, _pct(percent, fine)]
        if fine:
            argv.append("--fine")
        if failsafe_ms is not None:
            argv += ["--failsafe", str(int(failsafe_ms))]
        self._run(*argv)

    def move(self, percent: Union[int, float], *, fine: bool = False, failsafe_ms: Optional[int] = None) -> None:
        """Tracks forward (+) or backward (-), -100..=100 % (0x20). ``fine=True``: the 16-bit
        command (0x22) with two decimals. ``failsafe_ms``: set the link-loss timeout
        (50..=60000 ms) first; :class:`UnsupportedError` (and no motion) if the controller
        lacks it."""
        self._motion("move", percent, fine, failsafe_ms)

    def turn(self, percent: Union[int, float], *, fine: bool = False, failsafe_ms: Optional[int] = None) -> None:
        """Tracks turn, right (+) or left (-) (0x21; fine: 0x23)."""
        self._motion("turn", percent, fine, failsafe_ms)

    def rotate(self, percent: Union[int, float], *, fine: bool = False, failsafe_ms: Optional[int] = None) -> None:
        """Turret rotation (0x10; fine: 0x12)."""
        self._motion("rotate", percent, fine, failsafe_ms)

    def elevate(self, percent: Union[int, float], *, fine: bool = False, failsafe_ms: Optional[int] = None) -> None:
        """Cannon elevation (0x11; fine: 0x13)."""
        self._motion("elevate", percent, fine, failsafe_ms)

    def stop(self) -> None:
        """All four motions to 0."""
        self._run("stop")

    def laser(self, on: bool) -> None:
        """Laser on or off (0x30)."""
        self._run("laser", _on_off(on))

    def ir(self, on: bool) -> None:
        """IR on or off (0x31)."""
        self._run("ir", _on_off(on))

    def fire(self, pulse_ms: int) -> None:
        """Fire a pulse of 1..=255 ms (0x32), after checking the cannon is ready (0xE2):
        :class:`RejectedError` if it is not (cooling down, firing, disarmed, E-stop)."""
        self._run("fire", str(int(pulse_ms)))

    def lights(self, which: str, mode: str) -> None:
        """``which``: front or rear; ``mode``: off, on or blink (0x40, 0x41)."""
        self._run("lights", which, mode)

    def front_lights(self, mode: str) -> None:
        """Front lights: off, on or blink (0x40)."""
        self.lights("front", mode)

    def rear_lights(self, mode: str) -> None:
        """Rear lights: off, on or blink (0x41)."""
        self.lights("rear", mode)

    def emergency_stop(self) -> None:
        """E-stop (0xFF 0x00): every output off, latched until :meth:`resume`."""
        self._run("estop")

    def resume(self) -> None:
        """Resume (0xFF 0x01); targets stay 0. :class:`RejectedError` if a voltage fault
        still holds the latch."""
        self._run("resume")

    def arm(self) -> None:
        """Arm the weapon (0x33 0x01, extension)."""
        self._run("arm")

    def disarm(self) -> None:
        """Disarm the weapon (0x33 0x00, extension)."""
        self._run("disarm")

    def set_pec_required(self, on: bool) -> None:
        """PEC mandatory (0x60, extension). On also turns this driver's PEC on."""
        self._run("set", "pec-required", _on_off(on))

    def set_link_timeout(self, ms: int) -> None:
        """Link-loss timeout (0x61, extension): 0 (off) or 50..=60000 ms."""
        self._run("set", "link-timeout", "off" if ms == 0 else str(int(ms)))

    def set_arming_required(self, on: bool) -> None:
        """Weapon arming required (0x62, extension); setting it disarms."""
        self._run("set", "arming-required", _on_off(on))

    # ---- queries ----------------------------------------------------------------------

    def status(self) -> Status:
        """Status flags (0xF0)."""
        return Status._of(self._one("status"))

    def battery(self) -> Battery:
        """Battery (0xE0)."""
        j = self._one("battery")
        return Battery(j["centivolts"], j["kind"], j["relay"], j["status"])

    def position(self) -> Position:
        """Position (0xE1)."""
        j = self._one("position")
        return Position(j["x"], j["y"])

    def cannon_ready(self) -> bool:
        """Is the cannon ready (0xE2)."""
        return self._one("cannon")["ready"]

    def gps(self) -> Gps:
        """GPS (0xE3)."""
        j = self._one("gps")
        return Gps(j["lat_centideg"], j["lon_centideg"], j["alt_m"], j["fix"], j["satellites"])

    def gps_precise(self) -> GpsPrecise:
        """Precise GPS (0xE4, extension)."""
        j = self._one("gps", "--precise")
        return GpsPrecise(j["lat_e7"], j["lon_e7"], j["alt_mm"], j["fix"], j["satellites"])

    def all_sensors(self) -> Sensors:
        """All sensors in one read (0xEF)."""
        j = self._one("sensors")
        return Sensors(
            status=Status._of(j["status"]),
            battery_centivolts=j["battery_centivolts"],
            battery_status=j["battery_status"],
            position=Position(j["position"]["x"], j["position"]["y"]),
            left=j["tracks"]["left"],
            right=j["tracks"]["right"],
            rotate=j["turret"]["rotate"],
            elevate=j["turret"]["elevate"],
            fix=j["gps"]["fix"],
            satellites=j["gps"]["satellites"],
            last_error=j["last_error"],
            sequence=j["sequence"],
        )

    def telemetry(self, fields: Optional[Iterable[str]] = None) -> Telemetry:
        """A telemetry set (0x50 to select ``fields``, default all of
        :data:`TELEMETRY_FIELDS`, when they differ from the last selection; then 0xE5;
        extension)."""
        argv = ["telemetry"]
        if fields is not None:
            chosen = list(fields)
            bad = [f for f in chosen if f not in TELEMETRY_FIELDS]
            if bad or not chosen:
                raise InvalidArgument(
                    f"telemetry fields {bad or chosen!r}: choose from {TELEMETRY_FIELDS}",
                    cause="invalid_input",
                    exit_code=2,
                )
            argv += ["--fields", ",".join(chosen)]
        j = self._one(*argv)
        pos = j.get("position")
        tracks = j.get("tracks")
        turret = j.get("turret")
        gps = j.get("gps")
        return Telemetry(
            fields=frozenset(j["fields"]),
            status=Status._of(j["status"]) if "status" in j else None,
            battery_centivolts=j.get("battery_centivolts"),
            battery_status=j.get("battery_status"),
            position=Position(pos["x"], pos["y"]) if pos else None,
            tracks=(tracks["left"], tracks["right"]) if tracks else None,
            turret=(turret["rotate"], turret["elevate"]) if turret else None,
            gps=(gps["fix"], gps["satellites"]) if gps else None,
            last_error=j.get("last_error"),
            uptime_ms=j.get("uptime_ms"),
            cannon_ready=j.get("cannon_ready"),
        )

    def version(self) -> Optional[Version]:
        """Firmware, protocol and capabilities (0xF2); ``None`` for a plain v1 controller.
        Do not call it on the published reference firmware: it stops its periodic work on a
        code it does not know."""
        j = self._one("version")
        if not j["extended"]:
            return None
        caps = j["capabilities"]
        return Version(j["firmware"], j["protocol"], caps["raw"], frozenset(caps["names"]))

    def diagnostics(self) -> str:
        """The ASCII diagnostics summary (0xF1, extension)."""
        return self._one("diag")["text"]

    def counters(self) -> Counters:
        """Counters (0xF3, extension)."""
        j = self._one("counters")
        r = j["rejected"]
        return Counters(
            uptime_ms=j["uptime_ms"],
            frames=j["frames"],
            rejected_unknown_code=r["unknown_code"],
            rejected_wrong_length=r["wrong_length"],
            rejected_out_of_range=r["out_of_range"],
            rejected_pec=r["pec"],
            ignored_in_estop=j["ignored_in_estop"],
            fire_ignored=j["fire_ignored"],
            bus_timeouts=j["bus_timeouts"],
            link_losses=j["link_losses"],
            refused=j["refused"],
            reset_cause=j["reset_cause"],
            reset_cause_name=j["reset_cause_name"],
            watchdog_resets=j["watchdog_resets"],
        )

    def options(self) -> Options:
        """Options (0xF4, extension). While 0xF4 is still the controller's selection (the
        previous query was this one), a plain read that shows ``link_lost`` as it is;
        otherwise the query, whose write restores a lost link first."""
        j = self._one("options")
        return Options(j["pec_required"], j["link_timeout_ms"], j["arming_required"], j["armed"], j["link_lost"])


def _check_address(address: int) -> None:
    if isinstance(address, bool) or not isinstance(address, int) or not 0x08 <= address <= 0x77:
        raise InvalidArgument(
            f"address {address!r} is outside 0x08..=0x77", cause="invalid_input", exit_code=2
        )
