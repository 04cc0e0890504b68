"""The Python package over the virtual hull: typed results, simulated time, exceptions."""

import dataclasses

import pytest

from hull_controller import (
    Battery,
    BusError,
    Counters,
    Hull,
    HullError,
    InvalidArgument,
    Position,
    RejectedError,
    Sensors,
    Status,
    Telemetry,
    Version,
)


@pytest.fixture
def hull():
    return Hull.virtual()


def test_queries_return_typed_frozen_results(hull):
    b = hull.battery()
    assert isinstance(b, Battery)
    assert (b.centivolts, b.volts, b.relay, b.status) == (1201, 12.01, True, "Ok")
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.centivolts = 0
    s = hull.status()
    assert isinstance(s, Status)
    assert s.raw == 0x21 and s.flags == {"CANNON_READY", "BATTERY_RELAY"}
    assert s.cannon_ready and s.battery_relay and not s.emergency_stop and not s.laser_on
    assert hull.position() == Position(0, 0)
    assert hull.cannon_ready() is True
    v = hull.version()
    assert isinstance(v, Version)
    assert (v.firmware, v.protocol, v.capabilities_raw) == ("0.1.0", 1, 0x01FF)
    assert "LINK_LOSS" in v.capabilities
    assert hull.diagnostics().startswith("HC0.1.0 ")
    assert isinstance(hull.counters(), Counters)
    o = hull.options()
    assert (o.pec_required, o.link_timeout_ms, o.armed, o.link_lost) == (False, 0, False, False)


def test_the_board_inputs_reach_the_queries(hull):
    hull.set_position(-120, 4500)
    hull.set_gps(5152, -12, 35, 2, 9)
    hull.advance(5)
    assert hull.position() == Position(-120, 4500)
    g = hull.gps()
    assert (g.lat, g.lon, g.alt_m, g.fix, g.satellites) == (51.52, -0.12, 35, "Fix3D", 9)
    p = hull.gps_precise()
    assert (p.lat_e7, p.lon_e7, p.alt_mm) == (515_200_000, -1_200_000, 35_000)


def test_a_move_ramps_in_simulated_time(hull):
    t0 = hull.now_ms
    hull.move(50)
    first = hull.all_sensors()
    assert isinstance(first, Sensors)
    assert 0 < first.left < 50, "the ramp has only begun"
    hull.advance(1000)
    later = hull.all_sensors()
    assert (later.left, later.right) == (50, 50)
    assert later.sequence == first.sequence + 1
    assert hull.board()["duty"]["left"] > 0
    assert hull.now_ms >= t0 + 1000
    hull.turn(-20)
    hull.advance(1000)
    s = hull.all_sensors()
    assert s.left < s.right, "a left turn slows the left track"
    hull.stop()
    hull.advance(1000)
    s = hull.all_sensors()
    assert (s.left, s.right, s.rotate, s.elevate) == (0, 0, 0, 0)


def test_fine_moves_take_two_decimals(hull):
    hull.move(12.34, fine=True)
    hull.advance(1000)
    assert hull.all_sensors().left == 12, "the controller applies it at 1 %"
    with pytest.raises(InvalidArgument):
        hull.move(12.5)
    with pytest.raises(InvalidArgument):
        hull.move(1.234, fine=True)


def test_the_failsafe_stops_a_move_when_the_master_goes_quiet(hull):
    hull.move(100, failsafe_ms=200)
    assert hull.options().link_timeout_ms == 200
    hull.advance(1000)
    c = hull.counters()
    assert c.link_losses == 1
    s = hull.all_sensors()
    assert (s.left, s.right) == (0, 0)


def test_without_a_failsafe_a_move_goes_on(hull):
    hull.move(100)
    hull.advance(1000)
    assert hull.all_sensors().left == 100
    assert hull.counters().link_losses == 0


def test_switches_lights_and_estop(hull):
    hull.laser(True)
    hull.ir(True)
    hull.rear_lights("on")
    s = hull.status()
    assert s.laser_on and s.ir_on and s.rear_light_on
    assert hull.board()["outputs"]["laser"] is True
    hull.front_lights("blink")
    seen = set()
    for _ in range(40):
        hull.advance(50)
        seen.add(hull.board()["outputs"]["front"])
    assert seen == {True, False}
    hull.emergency_stop()
    s = hull.status()
    assert s.emergency_stop and not s.laser_on and not s.battery_relay
    hull.laser(True)
    assert not hull.board()["outputs"]["laser"], "ignored in E-stop"
    hull.resume()
    assert not hull.status().emergency_stop


def test_the_cannon_cools_down(hull):
    hull.fire(100)
    assert hull.board()["outputs"]["cannon"] is True
    with pytest.raises(RejectedError, match="not ready"):
        hull.fire(100)
    hull.advance(2200)
    assert hull.cannon_ready()
    hull.fire(10)


def test_arming(hull):
    hull.set_arming_required(True)
    assert hull.options().arming_required
    with pytest.raises(RejectedError):
        hull.fire(50)
    hull.arm()
    assert hull.options().armed
    hull.fire(50)
    hull.disarm()
    assert not hull.options().armed


def test_telemetry_selects_fields(hull):
    t = hull.telemetry(["uptime", "battery"])
    assert isinstance(t, Telemetry)
    assert t.fields == {"UPTIME", "BATTERY_CV"}
    assert t.battery_centivolts == 1201 and t.position is None and t.status is None
    hull.advance(500)
    t2 = hull.telemetry(["uptime", "battery"])
    assert t2.uptime_ms - t.uptime_ms >= 500
    full = hull.telemetry()
    assert full.status is not None and full.tracks == (0, 0) and full.cannon_ready is True
    with pytest.raises(InvalidArgument):
        hull.telemetry(["speed"])


def test_pec_on_every_frame_and_pec_mandatory():
    hull = Hull.virtual(pec=True)
    hull.laser(True)
    assert hull.status().laser_on
    plain = Hull.virtual()
    plain.set_pec_required(True)
    plain.laser(True)
    assert plain.status().laser_on
    assert plain.options().pec_required
    assert plain.counters().rejected_pec == 0


def test_link_timeout_setting(hull):
    hull.set_link_timeout(500)
    assert hull.options().link_timeout_ms == 500
    hull.set_link_timeout(0)
    assert hull.options().link_timeout_ms == 0
    with pytest.raises(InvalidArgument):
        hull.set_link_timeout(49)


def test_errors_are_typed():
    with pytest.raises(BusError) as e:
        Hull.virtual(address=0x09).status()
    assert "powered and wired" in e.value.hint
    assert e.value.exit_code == 3 and e.value.cause == "i2c"
    assert isinstance(e.value, HullError)
    with pytest.raises(BusError) as e:
        Hull(bus="/nonexistent/i2c-1")
    assert e.value.cause == "open" and "raspi-config" in e.value.hint
    hull = Hull.virtual()
    for bad in (lambda: hull.move(101), lambda: hull.fire(0), lambda: hull.lights("side", "on")):
        with pytest.raises(InvalidArgument):
            bad()
    with pytest.raises(ValueError):
        hull.turn(-100.5)
    with pytest.raises(InvalidArgument):
        Hull.virtual(address=0x80)
    with pytest.raises(InvalidArgument):
        hull.advance(-1)
