//! Property tests of the wire layer: response layouts round-trip, `decode` inverts
//! `Command::encode` (with PEC, and without it where the code allows: the 16-bit codes always
//! carry theirs), and `decode` agrees with a reference decoder written here from docs/protocol.md
//! §1–2 and §5 and the extension table of docs/protocol.md §6 on arbitrary bytes.
//!
//! Codes (in `tests/common`), lengths and the PEC are defined again, not taken from the crate
//! (the PEC with the `crc` crate's `CRC_8_SMBUS`), so a wrong constant in the crate cannot pass
//! its own test.
// The full protocol (default features); tests/v1_only.rs covers a build without `ext`.
#![cfg(feature = "ext")]

use crc::{Crc, CRC_8_SMBUS};
use hull_controller::target::RawFrame;
use hull_controller::wire::response::{
    AllSensors, Battery, BatteryStatus, BatteryType, Capabilities, CountersReport, FixType, Gps,
    GpsPrecise, Options, Position, Telemetry, TelemetryFields, Version, TELEMETRY_MAX,
};
use hull_controller::wire::{
    self, pec, Axis, CentiPercent, Code, Command, DecodeError, Light, LightMode, LinkTimeout,
    Percent, Query, Setting, Status,
};
use proptest::prelude::*;

mod common;
use common::code::*;
use common::ADDR;

/// 0x50's mask: bits 0–9.
const TELEMETRY_MASK: u16 = 0x03FF;

const SPEED_CODES: [u8; 4] = [TURRET_ROTATE, TURRET_ELEVATE, TRACKS_MOVE, TRACKS_TURN];
/// Codes whose data is a little-endian 16-bit value: `[code, lo, hi, pec]`, the PEC not
/// optional (the extension table of docs/protocol.md §6): `[code, lo, hi]` alone is rejected, error 4.
const WIDE_CODES: [u8; 6] = [
    TURRET_ROTATE_16,
    TURRET_ELEVATE_16,
    TRACKS_MOVE_16,
    TRACKS_TURN_16,
    TELEMETRY_SELECT,
    OPT_LINK_TIMEOUT,
];
const QUERY_CODES: [u8; 12] = [
    GET_BATTERY,
    GET_POSITION,
    GET_CANNON,
    GET_GPS,
    GET_ALL,
    GET_STATUS,
    GET_GPS_PRECISE,
    GET_TELEMETRY,
    GET_DIAGNOSTICS,
    GET_VERSION,
    GET_COUNTERS,
    GET_OPTIONS,
];
/// Codes with one data byte: `[code, data]` (+ PEC).
const BYTE_CODES: [u8; 13] = [
    TURRET_ROTATE,
    TURRET_ELEVATE,
    TRACKS_MOVE,
    TRACKS_TURN,
    LASER,
    IR,
    CANNON_FIRE,
    ARM,
    FRONT_LIGHTS,
    REAR_LIGHTS,
    OPT_PEC_REQUIRED,
    OPT_ARMING_REQUIRED,
    EMERGENCY_STOP,
];

fn known(code: u8) -> bool {
    code == READ_POINTER
        || BYTE_CODES.contains(&code)
        || WIDE_CODES.contains(&code)
        || QUERY_CODES.contains(&code)
}

/// docs/protocol.md §4: error codes.
const E_UNKNOWN: u8 = 1;
const E_LENGTH: u8 = 2;
const E_RANGE: u8 = 3;
const E_PEC: u8 = 4;

const SMBUS: Crc<u8> = Crc::<u8>::new(&CRC_8_SMBUS);

/// docs/protocol.md §5: CRC(addr<<1 | 0, bytes…).
fn pec_of_write(addr: u8, bytes: &[u8]) -> u8 {
    let mut d = SMBUS.digest();
    d.update(&[addr << 1]);
    d.update(bytes);
    d.finalize()
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 512,
        ..ProptestConfig::default()
    }
}

/// The range of a 16-bit code's value (the extension table of docs/protocol.md §6).
fn wide_in_range(code: u8, v: u16) -> bool {
    match code {
        TELEMETRY_SELECT => v & !TELEMETRY_MASK == 0,
        OPT_LINK_TIMEOUT => v == 0 || (50..=60_000).contains(&v),
        _ => (-10_000..=10_000).contains(&(v as i16)),
    }
}

/// The reference decoder: `Ok(canonical bytes of the command)` or `Err(error code)`.
fn reference(addr: u8, b: &[u8]) -> Result<Vec<u8>, u8> {
    let Some(&code) = b.first() else {
        return Ok(vec![]);
    };
    if !known(code) {
        return Err(E_UNKNOWN);
    }
    let pec_ok = |payload: usize| pec_of_write(addr, &b[..payload]) == b[payload];
    if code == READ_POINTER {
        return if b.len() == 1 {
            Ok(vec![code])
        } else {
            Err(E_LENGTH)
        };
    }
    if QUERY_CODES.contains(&code) {
        return match b.len() {
            1 | 2 => Ok(vec![code]),
            3 if pec_ok(2) => Ok(vec![code]),
            3 => Err(E_PEC),
            _ => Err(E_LENGTH),
        };
    }
    if WIDE_CODES.contains(&code) {
        match b.len() {
            // Three bytes is what a one-bit error in the code byte makes of a one-data-byte
            // write with its PEC: a 16-bit write without its PEC is rejected, whatever its value.
            3 => return Err(E_PEC),
            4 if pec_ok(3) => {}
            4 => return Err(E_PEC),
            _ => return Err(E_LENGTH),
        }
        return if wide_in_range(code, u16::from_le_bytes([b[1], b[2]])) {
            Ok(b[..3].to_vec())
        } else {
            Err(E_RANGE)
        };
    }
    match b.len() {
        2 => {}
        3 if pec_ok(2) => {}
        3 => return Err(E_PEC),
        _ => return Err(E_LENGTH),
    }
    let data = b[1];
    let ok = match code {
        c if SPEED_CODES.contains(&c) => data <= 200,
        LASER | IR | EMERGENCY_STOP | ARM | OPT_PEC_REQUIRED | OPT_ARMING_REQUIRED => data <= 1,
        CANNON_FIRE => true,
        FRONT_LIGHTS | REAR_LIGHTS => data <= 2,
        _ => unreachable!("{code:#04x}"),
    };
    if ok {
        Ok(vec![code, data])
    } else {
        Err(E_RANGE)
    }
}

fn percent() -> impl Strategy<Value = Percent> {
    (-100i8..=100).prop_map(|v| Percent::new(v).unwrap())
}

fn query() -> impl Strategy<Value = Query> {
    proptest::sample::select(Query::ALL.to_vec())
}

fn command() -> impl Strategy<Value = Command> {
    let axis = prop_oneof![
        Just(Axis::Move),
        Just(Axis::Turn),
        Just(Axis::Rotate),
        Just(Axis::Elevate)
    ];
    let axis2 = axis.clone();
    let light = prop_oneof![Just(Light::Front), Just(Light::Rear)];
    let mode = prop_oneof![
        Just(LightMode::Off),
        Just(LightMode::On),
        Just(LightMode::Blink)
    ];
    prop_oneof![
        Just(Command::Probe),
        Just(Command::ReadPointer),
        query().prop_map(Command::Select),
        (axis, percent()).prop_map(|(a, p)| Command::Speed(a, p)),
        any::<bool>().prop_map(Command::Laser),
        any::<bool>().prop_map(Command::Ir),
        any::<u8>().prop_map(|pulse_ms| Command::Fire { pulse_ms }),
        (light, mode).prop_map(|(l, m)| Command::Light(l, m)),
        Just(Command::EmergencyStop),
        Just(Command::Resume),
        (axis2, -10_000i16..=10_000)
            .prop_map(|(a, v)| Command::Speed16(a, CentiPercent::new(v).unwrap())),
        any::<bool>().prop_map(Command::Arm),
        (0..=TELEMETRY_MASK)
            .prop_map(|m| Command::SelectTelemetry(TelemetryFields::from_bits(m).unwrap())),
        any::<bool>().prop_map(|on| Command::Set(Setting::PecRequired(on))),
        any::<bool>().prop_map(|on| Command::Set(Setting::ArmingRequired(on))),
        prop_oneof![Just(0u16), 50u16..=60_000].prop_map(|ms| Command::Set(Setting::LinkTimeout(
            LinkTimeout::from_millis(ms).unwrap()
        ))),
    ]
}

/// Frames near the protocol's shape: known codes, short lengths, valid or broken PECs.
fn frame_bytes() -> impl Strategy<Value = Vec<u8>> {
    let codes: Vec<u8> = [READ_POINTER]
        .iter()
        .chain(&BYTE_CODES)
        .chain(&WIDE_CODES)
        .chain(&QUERY_CODES)
        .copied()
        .collect();
    let code = proptest::sample::select(codes);
    prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..8),
        (code.clone(), proptest::collection::vec(any::<u8>(), 0..4)).prop_map(|(c, rest)| [
            vec![c],
            rest
        ]
        .concat()),
        (code.clone(), any::<u8>(), any::<bool>()).prop_map(|(c, d, good)| {
            let p = pec_of_write(ADDR, &[c, d]);
            vec![c, d, if good { p } else { p ^ 0x5A }]
        }),
        (code, any::<i16>(), any::<bool>(), any::<bool>()).prop_map(|(c, v, with_pec, good)| {
            let [lo, hi] = v.to_le_bytes();
            let mut f = vec![c, lo, hi];
            if with_pec {
                let p = pec_of_write(ADDR, &f);
                f.push(if good { p } else { !p });
            }
            f
        }),
    ]
}

#[test]
fn pec_matches_crc_8_smbus() {
    assert_eq!(
        SMBUS.checksum(b"123456789"),
        0xF4,
        "the catalogue's check value"
    );
    for addr in 0x08..=0x77u8 {
        for bytes in [
            &[][..],
            &[0x20, 150],
            &[0xE0],
            &[0xFF, 0x00],
            &[1, 2, 3, 4, 5],
        ] {
            assert_eq!(pec::of_write(addr, bytes), pec_of_write(addr, bytes));
        }
    }
}

#[test]
fn codes_and_reserved_values_round_trip_exhaustively() {
    for b in 0..=u8::MAX {
        assert_eq!(u8::from(Code::from(b)), b);
        assert_eq!(u8::from(BatteryType::from(b)), b);
        assert_eq!(u8::from(BatteryStatus::from(b)), b);
        assert_eq!(u8::from(FixType::from(b)), b);
        assert_eq!(Status::from_bits_retain(b).bits(), b);
        assert_eq!(
            matches!(Code::from(b), Code::Unknown(_)),
            !known(b),
            "{b:#04x}"
        );
        assert_eq!(
            Query::from_code(b).map(Query::code),
            QUERY_CODES.contains(&b).then_some(b)
        );
    }
    // docs/protocol.md §8 lengths.
    // The extension table of docs/protocol.md §6: each response starts with its code; 0xE5's longest is the
    // code, the mask and all ten fields.
    let lens = [
        (GET_BATTERY, 5),
        (GET_POSITION, 4),
        (GET_CANNON, 1),
        (GET_GPS, 8),
        (GET_ALL, 16),
        (GET_STATUS, 1),
        (GET_GPS_PRECISE, 15),
        (GET_TELEMETRY, 3 + 1 + 2 + 1 + 4 + 2 + 2 + 2 + 1 + 4 + 1),
        (GET_DIAGNOSTICS, 32),
        (GET_VERSION, 9),
        (GET_COUNTERS, 27),
        (GET_OPTIONS, 7),
    ];
    for (code, len) in lens {
        assert_eq!(
            Query::from_code(code).unwrap().response_len(),
            len,
            "{code:#04x}"
        );
    }
}

/// `From<Gps> for GpsPrecise` multiplies an i16 in 0.01° by 100 000 in i32: it overflows for
/// |value| > 21474 (214.74°), which an i16 holds. Valid latitudes and longitudes fit, but a
/// board's GPS parser can hand over anything, and `Controller::tick` calls it on every pass
/// through the default `GpsSource::gps_precise`: it once panicked in a debug build (a wrapped
/// value in release); it saturates now.
#[test]

fn gps_precise_from_gps_does_not_overflow() {
    let g = Gps {
        lat_centideg: i16::MAX,
        lon_centideg: i16::MIN,
        alt_m: 0,
        fix: FixType::Fix2D,
        satellites: 4,
    };
    let p = GpsPrecise::from(g);
    assert!(p.lat_e7 > 0 && p.lon_e7 < 0);
}

/// docs/protocol.md §5: "A bad PEC: frame ignored". A single bit error in the code byte of
/// `[0x20, 150, pec]` (Tracks Move +50 % with PEC) gives `[0x22, 150, pec]`: three bytes of the
/// 16-bit Tracks Move, value `pec << 8 | 150` in 0.01 %, which was once accepted as a write
/// without PEC whenever that value was in range. Fourteen such flips exist: 0x10 → 0x12, 0x50;
/// 0x11 → 0x13; 0x20 → 0x22; 0x21 → 0x23, 0x61; 0x32 → 0x22, 0x12; 0x33 → 0x23, 0x13;
/// 0x40 → 0x50; 0x41 → 0x61; 0x60 → 0x61; 0x62 → 0x22. The 16-bit codes always carry their
/// PEC now, so each is rejected as a missing PEC (error 4), in range or not.
#[test]
fn a_flip_into_a_16_bit_code_is_caught_by_the_pec() {
    let mut hits = vec![];
    let mut flips = std::collections::BTreeSet::new();
    let mut in_range = 0;
    for code in BYTE_CODES {
        for data in 0..=u8::MAX {
            if reference(ADDR, &[code, data]).is_err() {
                continue;
            }
            let p = pec_of_write(ADDR, &[code, data]);
            for bit in 0..8 {
                let frame = [code ^ (1 << bit), data, p];
                let got = wire::decode(ADDR, &frame);
                if let Ok(f) = got {
                    hits.push((frame, f.command));
                }
                if WIDE_CODES.contains(&frame[0]) {
                    // Caught by the rule, not by chance: no PEC where one is required.
                    assert_eq!(
                        got,
                        Err(DecodeError::PecMissing { code: frame[0] }),
                        "{frame:02x?}"
                    );
                    assert_eq!(reference(ADDR, &frame), Err(E_PEC), "{frame:02x?}");
                    flips.insert((code, bit));
                    in_range += wide_in_range(frame[0], u16::from_le_bytes([data, p])) as usize;
                }
            }
        }
    }
    assert!(
        hits.is_empty(),
        "{} corrupted frames accepted, e.g. {:02x?}",
        hits.len(),
        &hits[..hits.len().min(3)]
    );
    assert_eq!(
        flips.len(),
        14,
        "every flip into a 16-bit code was tried: {flips:02x?}"
    );
    // The danger is real: some carry a value the 16-bit code would obey, were it unprotected.
    assert!(in_range > 0, "no flipped frame with an in-range value");
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn battery_round_trips(cv in any::<u16>(), kind in any::<u8>(), relay in any::<bool>(), status in any::<u8>()) {
        let b = Battery { centivolts: cv, kind: kind.into(), relay, status: status.into() };
        let bytes = b.encode();
        // [Vlow, Vhigh, Type, Relay, Status]
        prop_assert_eq!(bytes, [cv as u8, (cv >> 8) as u8, kind, relay as u8, status]);
        prop_assert_eq!(Battery::decode(&bytes), b);
        prop_assert_eq!(Battery::decode(&bytes).millivolts(), cv as u32 * 10);
    }

    #[test]
    fn battery_bytes_round_trip(mut bytes in any::<[u8; 5]>()) {
        let again = Battery::decode(&bytes).encode();
        bytes[3] = (bytes[3] != 0) as u8; // the relay byte reads as a bool
        prop_assert_eq!(again, bytes);
    }

    #[test]
    fn position_round_trips(x in any::<i16>(), y in any::<i16>(), bytes in any::<[u8; 4]>()) {
        let p = Position { x, y };
        let e = p.encode();
        prop_assert_eq!(e, [x as u8, (x >> 8) as u8, y as u8, (y >> 8) as u8]);
        prop_assert_eq!(Position::decode(&e), p);
        prop_assert_eq!(Position::decode(&bytes).encode(), bytes);
    }

    #[test]
    fn gps_round_trips(
        lat in any::<i16>(), lon in any::<i16>(), alt in any::<i16>(),
        fix in any::<u8>(), sats in any::<u8>(), bytes in any::<[u8; 8]>(),
    ) {
        let g = Gps { lat_centideg: lat, lon_centideg: lon, alt_m: alt, fix: fix.into(), satellites: sats };
        let e = g.encode();
        let le = |v: i16| v.to_le_bytes();
        prop_assert_eq!(&e[0..2], &le(lat));
        prop_assert_eq!(&e[2..4], &le(lon));
        prop_assert_eq!(&e[4..6], &le(alt));
        prop_assert_eq!((e[6], e[7]), (fix, sats));
        prop_assert_eq!(Gps::decode(&e), g);
        prop_assert_eq!(Gps::decode(&bytes).encode(), bytes);
    }

    #[test]
    fn all_sensors_round_trips(
        status in any::<u8>(), cv in any::<u16>(), bstat in any::<u8>(), x in any::<i16>(), y in any::<i16>(),
        speeds in any::<[i8; 4]>(), fix in any::<u8>(), sats in any::<u8>(), err in any::<u8>(), seq in any::<u8>(),
        bytes in any::<[u8; 16]>(),
    ) {
        let a = AllSensors {
            status: Status::from_bits_retain(status),
            battery_centivolts: cv,
            battery_status: bstat.into(),
            position: Position { x, y },
            left: speeds[0],
            right: speeds[1],
            rotate: speeds[2],
            elevate: speeds[3],
            fix: fix.into(),
            satellites: sats,
            last_error: err,
            sequence: seq,
        };
        let e = a.encode();
        // docs/protocol.md §8: 0 status · 1–2 cV · 3 battery status · 4–5 X · 6–7 Y · 8–11 speeds ·
        // 12 fix · 13 satellites · 14 last error · 15 sequence.
        let mut want = [0u8; 16];
        want[0] = status;
        want[1..3].copy_from_slice(&cv.to_le_bytes());
        want[3] = bstat;
        want[4..6].copy_from_slice(&x.to_le_bytes());
        want[6..8].copy_from_slice(&y.to_le_bytes());
        for (w, s) in want[8..12].iter_mut().zip(speeds) {
            *w = s as u8;
        }
        want[12..16].copy_from_slice(&[fix, sats, err, seq]);
        prop_assert_eq!(e, want);
        prop_assert_eq!(AllSensors::decode(&e), a);
        prop_assert_eq!(AllSensors::decode(&bytes).encode(), bytes);
    }

    #[test]
    fn gps_precise_round_trips(lat in any::<i32>(), lon in any::<i32>(), alt in any::<i32>(), fix in any::<u8>(), sats in any::<u8>()) {
        let g = GpsPrecise { lat_e7: lat, lon_e7: lon, alt_mm: alt, fix: fix.into(), satellites: sats };
        let e = g.encode();
        prop_assert_eq!(e[0], GET_GPS_PRECISE);
        prop_assert_eq!(&e[1..5], &lat.to_le_bytes());
        prop_assert_eq!(&e[5..9], &lon.to_le_bytes());
        prop_assert_eq!(&e[9..13], &alt.to_le_bytes());
        prop_assert_eq!((e[13], e[14]), (fix, sats));
        prop_assert_eq!(GpsPrecise::decode(&e), g);
    }

    #[test]
    fn gps_precise_from_gps_rescales(lat in -9000i16..=9000, lon in -18000i16..=18000, alt in any::<i16>()) {
        // Valid coordinates only: beyond ±214.74° the i32 product overflows (bug reported,
        // see `gps_precise_from_gps_does_not_overflow`).
        let g = Gps { lat_centideg: lat, lon_centideg: lon, alt_m: alt, fix: FixType::Fix3D, satellites: 7 };
        let p = GpsPrecise::from(g);
        prop_assert_eq!((p.lat_e7, p.lon_e7, p.alt_mm), (lat as i32 * 100_000, lon as i32 * 100_000, alt as i32 * 1000));
    }

    #[test]
    fn telemetry_round_trips_the_selected_fields(
        mask in 0..=TELEMETRY_MASK, status in any::<u8>(), cv in any::<u16>(), bstat in any::<u8>(),
        x in any::<i16>(), y in any::<i16>(), speeds in any::<[i8; 4]>(), fix in any::<u8>(),
        sats in any::<u8>(), err in any::<u8>(), uptime in any::<u32>(), ready in any::<bool>(),
    ) {
        let fields = TelemetryFields::from_bits(mask).unwrap();
        let t = Telemetry {
            status: Status::from_bits_retain(status),
            battery_centivolts: cv,
            battery_status: bstat.into(),
            position: Position { x, y },
            tracks: [speeds[0], speeds[1]],
            turret: [speeds[2], speeds[3]],
            fix: fix.into(),
            satellites: sats,
            last_error: err,
            uptime_ms: uptime,
            cannon_ready: ready,
        };
        let mut buf = [0u8; TELEMETRY_MAX];
        let n = t.encode(fields, &mut buf);
        prop_assert_eq!(n, fields.response_len());
        prop_assert_eq!(&buf[..3], &[GET_TELEMETRY, mask as u8, (mask >> 8) as u8]);
        let r = Telemetry::decode(&buf[..n]).unwrap();
        prop_assert_eq!(r.fields, fields);
        let has = |bit: u16| mask & (1 << bit) != 0;
        prop_assert_eq!(r.status, has(0).then_some(t.status));
        prop_assert_eq!(r.battery_centivolts, has(1).then_some(cv));
        prop_assert_eq!(r.battery_status, has(2).then_some(t.battery_status));
        prop_assert_eq!(r.position, has(3).then_some(t.position));
        prop_assert_eq!(r.tracks, has(4).then_some(t.tracks));
        prop_assert_eq!(r.turret, has(5).then_some(t.turret));
        prop_assert_eq!(r.gps_fix, has(6).then_some((t.fix, sats)));
        prop_assert_eq!(r.last_error, has(7).then_some(err));
        prop_assert_eq!(r.uptime_ms, has(8).then_some(uptime));
        prop_assert_eq!(r.cannon_ready, has(9).then_some(ready));
        // A short or mislabelled response does not decode.
        if n > 3 {
            prop_assert!(Telemetry::decode(&buf[..n - 1]).is_none());
        }
        let mut wrong = buf;
        wrong[0] ^= 1;
        prop_assert!(Telemetry::decode(&wrong[..n]).is_none());
        // Bits no field has (kept by `from_bits_retain`) change neither the length nor a
        // byte of the response.
        let unknown = TelemetryFields::from_bits_retain(mask | !TELEMETRY_MASK);
        prop_assert_eq!(unknown.response_len(), n);
        let mut again = [0u8; TELEMETRY_MAX];
        prop_assert_eq!(t.encode(unknown, &mut again), n);
        prop_assert_eq!(again, buf);
    }

    #[test]
    fn version_counters_and_options_round_trip(
        v in any::<[u8; 4]>(), caps in any::<u16>(), uptime in any::<u32>(), words in any::<[u16; 10]>(),
        tail in any::<[u8; 2]>(), flags in any::<[bool; 4]>(), timeout in any::<u16>(),
    ) {
        let ver = Version { major: v[0], minor: v[1], patch: v[2], protocol: v[3], capabilities: Capabilities::from_bits_retain(caps) };
        let e = ver.encode();
        prop_assert_eq!(&e[..3], &[GET_VERSION, b'H', b'C']);
        prop_assert_eq!(Version::decode(&e), Some(ver));
        let mut bad = e;
        bad[1] = b'X';
        prop_assert_eq!(Version::decode(&bad), None);

        let c = CountersReport {
            uptime_ms: uptime,
            frames: words[0],
            rejected: [words[1], words[2], words[3], words[4]],
            ignored_in_estop: words[5],
            fire_ignored: words[6],
            bus_timeouts: words[7],
            link_losses: words[8],
            refused: words[9],
            reset_cause: tail[0],
            watchdog_resets: tail[1],
        };
        let e = c.encode();
        prop_assert_eq!(e[0], GET_COUNTERS);
        prop_assert_eq!(&e[1..5], &uptime.to_le_bytes());
        for (i, w) in words.iter().enumerate() {
            prop_assert_eq!(&e[5 + 2 * i..7 + 2 * i], &w.to_le_bytes());
        }
        prop_assert_eq!(&e[25..], &tail);
        prop_assert_eq!(CountersReport::decode(&e), c);

        let o = Options { pec_required: flags[0], link_timeout_ms: timeout, arming_required: flags[1], armed: flags[2], link_lost: flags[3] };
        let e = o.encode();
        let [t0, t1] = timeout.to_le_bytes();
        prop_assert_eq!(e, [GET_OPTIONS, flags[0] as u8, t0, t1, flags[1] as u8, flags[2] as u8, flags[3] as u8]);
        prop_assert_eq!(Options::decode(&e), o);
    }

    #[test]
    fn decode_inverts_encode(c in command(), addr in 0x08u8..=0x77) {
        let plain = c.encode();
        prop_assert!(plain.as_bytes().len() <= 3);
        // The 16-bit codes always carry their PEC: `[code, lo, hi]` alone is rejected.
        let wide = plain.as_bytes().first().is_some_and(|b| WIDE_CODES.contains(b));
        prop_assert_eq!(c.pec_always(), wide);
        if wide {
            let missing = Err(DecodeError::PecMissing { code: plain.as_bytes()[0] });
            prop_assert_eq!(wire::decode(addr, plain.as_bytes()), missing);
            prop_assert_eq!(RawFrame::new(plain.as_bytes()).decode(addr), missing);
        } else {
            let f = wire::decode(addr, plain.as_bytes()).unwrap();
            prop_assert_eq!(f.command, c);
            prop_assert!(!f.pec);
            prop_assert_eq!(RawFrame::new(plain.as_bytes()).decode(addr).unwrap().command, c);
        }
        if !matches!(c, Command::Probe | Command::ReadPointer) {
            // docs/protocol.md §1 defines no PEC form of the probe or the read pointer.
            let with = plain.with_pec(addr);
            let bytes = with.as_bytes();
            prop_assert_eq!(bytes.len(), plain.as_bytes().len() + 1);
            prop_assert_eq!(*bytes.last().unwrap(), pec_of_write(addr, plain.as_bytes()));
            let f = wire::decode(addr, bytes).unwrap();
            prop_assert_eq!(f.command, c);
            prop_assert_eq!(RawFrame::new(bytes).decode(addr), Ok(f));
            // `[query, pec]` cannot be told from `[query, x]`: a query's PEC is not seen as one.
            prop_assert_eq!(f.pec, !matches!(c, Command::Select(_)));
        }
    }

    #[test]
    fn encode_is_canonical(c in command()) {
        let b = c.encode();
        let want: Vec<u8> = match c {
            Command::Probe => vec![],
            Command::ReadPointer => vec![READ_POINTER],
            Command::Select(q) => vec![q.code()],
            Command::Speed(axis, p) => {
                let code = match axis {
                    Axis::Move => TRACKS_MOVE,
                    Axis::Turn => TRACKS_TURN,
                    Axis::Rotate => TURRET_ROTATE,
                    Axis::Elevate => TURRET_ELEVATE,
                };
                vec![code, (p.get() as i16 + 100) as u8]
            }
            Command::Laser(on) => vec![LASER, on as u8],
            Command::Ir(on) => vec![IR, on as u8],
            Command::Fire { pulse_ms } => vec![CANNON_FIRE, pulse_ms],
            Command::Light(Light::Front, m) => vec![FRONT_LIGHTS, m as u8],
            Command::Light(Light::Rear, m) => vec![REAR_LIGHTS, m as u8],
            Command::EmergencyStop => vec![EMERGENCY_STOP, 0],
            Command::Resume => vec![EMERGENCY_STOP, 1],
            Command::Speed16(axis, v) => {
                let code = match axis {
                    Axis::Move => TRACKS_MOVE_16,
                    Axis::Turn => TRACKS_TURN_16,
                    Axis::Rotate => TURRET_ROTATE_16,
                    Axis::Elevate => TURRET_ELEVATE_16,
                };
                [vec![code], v.get().to_le_bytes().to_vec()].concat()
            }
            Command::Arm(on) => vec![ARM, on as u8],
            Command::SelectTelemetry(f) => [vec![TELEMETRY_SELECT], f.bits().to_le_bytes().to_vec()].concat(),
            Command::Set(Setting::PecRequired(on)) => vec![OPT_PEC_REQUIRED, on as u8],
            Command::Set(Setting::ArmingRequired(on)) => vec![OPT_ARMING_REQUIRED, on as u8],
            Command::Set(Setting::LinkTimeout(t)) => [vec![OPT_LINK_TIMEOUT], t.millis().to_le_bytes().to_vec()].concat(),
        };
        prop_assert_eq!(b.as_bytes(), &want[..]);
    }

    #[test]
    fn decode_agrees_with_the_reference(bytes in frame_bytes()) {
        let got = wire::decode(ADDR, &bytes);
        let want = reference(ADDR, &bytes);
        match (&got, &want) {
            (Ok(f), Ok(canonical)) => {
                let encoded = f.command.encode();
                prop_assert_eq!(encoded.as_bytes(), &canonical[..], "{:02x?}", bytes);
                let wide = bytes.first().is_some_and(|c| WIDE_CODES.contains(c));
                let with_pec = if wide { 4 } else { 3 };
                prop_assert_eq!(f.pec, bytes.len() == with_pec, "only full-length frames carry a PEC");
            }
            (Err(e), Err(code)) => prop_assert_eq!(e.code() as u8, *code, "{:02x?}: {:?}", bytes, e),
            _ => prop_assert!(false, "{:02x?}: crate {:?}, reference {:?}", bytes, got, want),
        }
        // The error carries what it names.
        match got {
            Err(DecodeError::UnknownCode(c)) => prop_assert_eq!(c, bytes[0]),
            Err(DecodeError::WrongLength { code, len }) => prop_assert_eq!((code, len), (bytes[0], bytes.len())),
            Err(DecodeError::OutOfRange { code, data }) => {
                let want = if WIDE_CODES.contains(&bytes[0]) {
                    u16::from_le_bytes([bytes[1], bytes[2]])
                } else {
                    bytes[1] as u16
                };
                prop_assert_eq!((code, data), (bytes[0], want));
            }
            Err(DecodeError::PecMismatch { expected, received }) => {
                let n = bytes.len() - 1;
                let wide = WIDE_CODES.contains(&bytes[0]);
                prop_assert_eq!(n, if wide { 3 } else { 2 }, "a PEC byte was there: {:02x?}", bytes);
                prop_assert_eq!(expected, pec_of_write(ADDR, &bytes[..n]));
                prop_assert_eq!(received, bytes[n]);
            }
            Err(DecodeError::PecMissing { code }) => {
                // Decode alone requires a PEC only of the 16-bit codes, written as 3 bytes.
                prop_assert_eq!(code, bytes[0]);
                prop_assert!(WIDE_CODES.contains(&code) && bytes.len() == 3, "{:02x?}", bytes);
            }
            Ok(_) => {}
        }
    }

    #[test]
    fn raw_frame_decodes_like_wire(bytes in proptest::collection::vec(any::<u8>(), 0..40), addr in any::<u8>()) {
        let f = RawFrame::new(&bytes);
        prop_assert_eq!(f.len(), bytes.len());
        prop_assert_eq!(f.kept(), &bytes[..bytes.len().min(RawFrame::KEPT)]);
        prop_assert_eq!(f.decode(addr), wire::decode(addr, &bytes));
    }

    #[test]
    fn a_decoded_frame_re_encodes_to_itself(bytes in frame_bytes()) {
        if let Ok(f) = wire::decode(ADDR, &bytes) {
            let plain = f.command.encode();
            let canonical = if f.command.pec_always() { plain.with_pec(ADDR) } else { plain };
            let again = wire::decode(ADDR, canonical.as_bytes()).unwrap();
            prop_assert_eq!(again.command, f.command);
        }
    }

    #[test]
    fn a_single_bit_error_in_a_pec_frame_is_rejected(c in command(), bit in 0usize..32, addr in 0x08u8..=0x77) {
        let with = c.encode().with_pec(addr);
        let mut bytes = with.as_bytes().to_vec();
        prop_assume!(bytes.len() >= 3);
        let bit = bit % (bytes.len() * 8);
        bytes[bit / 8] ^= 1 << (bit % 8);
        let got = wire::decode(addr, &bytes);
        prop_assert!(got.is_err(), "{:02x?} accepted: {:?}", bytes, got);
        if bytes.len() == 3 && WIDE_CODES.contains(&bytes[0]) {
            // A flip that turns the code into a 16-bit code: three bytes of a code that always
            // carries its PEC (see `a_flip_into_a_16_bit_code_is_caught_by_the_pec`).
            prop_assert_eq!(got, Err(DecodeError::PecMissing { code: bytes[0] }));
        }
    }

    #[test]
    fn the_pec_covers_the_address(c in command(), a in 0x08u8..=0x77, b in 0x08u8..=0x77) {
        prop_assume!(a != b);
        let with = c.encode().with_pec(a);
        prop_assume!(with.as_bytes().len() >= 3);
        let is_pec_error = matches!(wire::decode(b, with.as_bytes()), Err(DecodeError::PecMismatch { .. }));
        prop_assert!(is_pec_error);
    }

    #[test]
    fn long_frames_are_rejected_with_their_code(code in any::<u8>(), len in 5usize..600) {
        let bytes = vec![code; len];
        let want = if reference(ADDR, &bytes[..1]) == Err(E_UNKNOWN) { E_UNKNOWN } else { E_LENGTH };
        prop_assert_eq!(RawFrame::new(&bytes).decode(ADDR).unwrap_err().code() as u8, want);
        prop_assert_eq!(wire::decode(ADDR, &bytes).unwrap_err().code() as u8, want);
    }
}

// The target's PEC of a read combined with a write covers the whole write, address byte
// included: check it on writes of every length, longer than the bytes the target keeps too.
#[cfg(feature = "ext")]
proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_combined_read_pec_covers_any_write(
        select in query(),
        write in proptest::collection::vec(any::<u8>(), 0..12),
        image in proptest::collection::vec(any::<u8>(), hull_controller::target::SNAPSHOT),
    ) {
        use hull_controller::target::{Direction, Responses, Target};
        let mut r = Responses::ZERO;
        r.battery.copy_from_slice(&image[..5]);
        r.position.copy_from_slice(&image[5..9]);
        r.gps.copy_from_slice(&image[9..17]);
        r.all_sensors.copy_from_slice(&image[17..33]);
        r.status = hull_controller::wire::Status::from_bits_retain(image[33]);
        r.status_cleared = r.status;
        let mut t = Target::new(ADDR, r);
        // Select a query in a transaction of its own, then write any bytes and read in one.
        t.start(Direction::Write);
        t.write(select.code());
        t.stop();
        t.start(Direction::Write);
        for &b in &write {
            t.write(b);
        }
        t.start(Direction::Read);
        let n = t.read_remaining();
        prop_assert!(n >= 1);
        let got: Vec<u8> = (0..n).map(|_| t.read_byte()).collect();
        t.stop();
        let mut d = SMBUS.digest();
        d.update(&[ADDR << 1]);
        d.update(&write);
        d.update(&[ADDR << 1 | 1]);
        d.update(&got[..n - 1]);
        prop_assert_eq!(got[n - 1], d.finalize(), "write {:02x?}, read {:02x?}", write, got);
    }
}
