//! `Connection` against a scripted bus (embedded-hal-mock): the exact transactions each command
//! and query makes, and what it prints.

use clap::Parser;
use embedded_hal_mock::eh1::delay::NoopDelay;
use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
use hull_cli::cli::Cli;
use hull_cli::errors::{EXIT_BUS, EXIT_PROTOCOL, EXIT_USAGE};
use hull_cli::run::{Connection, Output};

type MockConnection = Connection<Mock, Box<dyn FnMut() -> u32>, NoopDelay>;

fn connection(expect: &[Transaction]) -> MockConnection {
    // A clock far ahead at each call: the spacing never waits here.
    let mut t = 0u32;
    let clock: Box<dyn FnMut() -> u32> = Box::new(move || {
        t += 100;
        t
    });
    Connection::new(Mock::new(expect), 0x08, false, clock, NoopDelay)
}

/// Runs `line` on the connection: the printed lines, or the failure's exit code and message.
fn lines(s: &mut MockConnection, line: &str) -> Result<Vec<String>, (u8, String)> {
    let cli = Cli::try_parse_from(std::iter::once("hull").chain(line.split_whitespace()))
        .unwrap_or_else(|e| panic!("{line}: {e}"));
    let mut buf = Vec::new();
    let mut out = Output {
        json: cli.json,
        out: &mut buf,
    };
    s.run(&cli.command, &mut out)
        .map_err(|f| (f.code, f.message))?;
    Ok(String::from_utf8(buf)
        .unwrap()
        .lines()
        .map(String::from)
        .collect())
}

fn finish(s: MockConnection) {
    s.into_driver().destroy().done();
}

fn one(text: &str) -> Result<Vec<String>, (u8, String)> {
    Ok(vec![text.to_string()])
}

#[test]
fn runs_v1_commands_and_queries_on_the_bus() {
    let mut s = connection(&[
        Transaction::write(0x08, vec![0x20, 150]),
        Transaction::write(0x08, vec![0x21, 80]),
        Transaction::write(0x08, vec![0x10, 200]),
        Transaction::write(0x08, vec![0x11, 0]),
        Transaction::write_read(0x08, vec![0xE2], vec![1]),
        Transaction::write(0x08, vec![0x32, 128]),
        Transaction::write(0x08, vec![0x30, 1]),
        Transaction::write(0x08, vec![0x31, 0]),
        Transaction::write(0x08, vec![0x41, 2]),
        Transaction::write(0x08, vec![0xFF, 0]),
        Transaction::write(0x08, vec![0xFF, 1]),
        Transaction::write_read(0x08, vec![0xF0], vec![0x21]),
        Transaction::write_read(0x08, vec![0xE0], vec![0xB0, 0x04, 2, 1, 0]),
        Transaction::write_read(0x08, vec![0xF0], vec![0xA1]),
        Transaction::write_read(0x08, vec![0xE1], vec![0x88, 0xFF, 0x94, 0x11]),
        Transaction::write_read(0x08, vec![0xE3], vec![0x20, 0x14, 0xF4, 0xFF, 35, 0, 2, 9]),
    ]);
    assert_eq!(lines(&mut s, "move 50"), one("Move +50 %"));
    assert_eq!(lines(&mut s, "turn -20"), one("Turn -20 %"));
    assert_eq!(lines(&mut s, "rotate 100"), one("Rotate +100 %"));
    assert_eq!(lines(&mut s, "elevate -100"), one("Elevate -100 %"));
    assert_eq!(lines(&mut s, "fire 128"), one("fired a 128 ms pulse"));
    assert_eq!(lines(&mut s, "laser on"), one("laser on"));
    assert_eq!(lines(&mut s, "ir off"), one("IR off"));
    assert_eq!(lines(&mut s, "lights rear blink"), one("Rear lights Blink"));
    assert_eq!(
        lines(&mut s, "estop"),
        one("E-stop latched: every output off until resume")
    );
    assert_eq!(
        lines(&mut s, "resume"),
        one("resumed: targets stay 0 until new commands")
    );
    assert_eq!(
        lines(&mut s, "battery"),
        one("battery 12.00 V (LiPo2S), relay closed, Ok")
    );
    assert_eq!(
        lines(&mut s, "status --json"),
        one(
            r#"{"type":"status","raw":161,"flags":["CANNON_READY","BATTERY_RELAY","EMERGENCY_STOP"]}"#
        )
    );
    assert_eq!(
        lines(&mut s, "position --json"),
        one(r#"{"type":"position","x":-120,"y":4500}"#)
    );
    assert_eq!(
        lines(&mut s, "gps"),
        one("gps lat 51.52° lon -0.12° alt 35 m, Fix3D, 9 satellites")
    );
    finish(s);
}

#[test]
fn fire_refuses_when_not_ready_and_resume_when_latched() {
    let mut s = connection(&[
        Transaction::write_read(0x08, vec![0xE2], vec![0]),
        Transaction::write(0x08, vec![0xFF, 1]),
        Transaction::write_read(0x08, vec![0xF0], vec![0x80]),
    ]);
    let (code, msg) = lines(&mut s, "fire 10").unwrap_err();
    assert_eq!(code, EXIT_PROTOCOL);
    assert!(msg.contains("not ready"), "{msg}");
    let (code, msg) = lines(&mut s, "resume").unwrap_err();
    assert_eq!(code, EXIT_PROTOCOL);
    assert!(msg.contains("still in E-stop"), "{msg}");
    finish(s);
}

#[test]
fn sensors_watch_notices_a_reboot() {
    let mut a = [0u8; 16];
    a[15] = 5;
    let b = [0u8; 16];
    let mut s = connection(&[
        Transaction::write_read(0x08, vec![0xEF], a.to_vec()),
        Transaction::write_read(0x08, vec![0xEF], b.to_vec()),
    ]);
    let out = lines(&mut s, "sensors --watch 20 --count 2").unwrap();
    assert_eq!(out.len(), 3, "{out:?}");
    assert!(out[0].starts_with("seq   5"), "{out:?}");
    assert_eq!(out[1], "controller rebooted (sequence 0)");
    assert!(out[2].starts_with("seq   0"), "{out:?}");
    finish(s);
}

/// 0xF2 as this crate's controller answers: 0.1.0, protocol 1, `caps`.
fn version_script(caps: u16) -> Vec<Transaction> {
    let [c0, c1] = caps.to_le_bytes();
    vec![
        Transaction::write(0x08, vec![0xF2]),
        Transaction::read(0x08, vec![0xF2, b'H', b'C', 0, 1, 0, 1, c0, c1]),
    ]
}

/// 0xF2 as a plain v1 controller answers: its status byte, then zeros, at every read.
fn v1_version_script() -> Vec<Transaction> {
    let mut v = vec![Transaction::write(0x08, vec![0xF2])];
    for _ in 0..3 {
        v.push(Transaction::read(0x08, vec![0x21, 0, 0, 0, 0, 0, 0, 0, 0]));
    }
    v
}

#[test]
fn version_of_an_extended_and_of_a_v1_controller() {
    let mut script = version_script(0x01FF);
    script.extend(v1_version_script());
    let mut s = connection(&script);
    let out = lines(&mut s, "version").unwrap();
    assert_eq!(out.len(), 1);
    assert!(
        out[0].starts_with("firmware 0.1.0, protocol 1, capabilities 0x01ff: PEC PARAMS_16"),
        "{out:?}"
    );
    assert_eq!(
        lines(&mut s, "version --json"),
        one(r#"{"type":"version","extended":false}"#)
    );
    finish(s);
}

#[test]
fn extension_commands_probe_once_then_talk() {
    let mut script = version_script(0x01FF);
    let mut diag = vec![0xF1];
    diag.extend_from_slice(b"HC0.1.0 S21 E0 B1201 U42");
    diag.resize(32, 0);
    script.push(Transaction::write(0x08, vec![0xF1]));
    script.push(Transaction::read(0x08, diag));
    let mut counters = vec![0xF3];
    counters.extend_from_slice(&1500u32.to_le_bytes());
    for w in [40u16, 1, 2, 3, 4, 5, 6, 7, 8, 9] {
        counters.extend_from_slice(&w.to_le_bytes());
    }
    counters.extend_from_slice(&[3, 1]);
    script.push(Transaction::write(0x08, vec![0xF3]));
    script.push(Transaction::read(0x08, counters));
    // options: the peek finds 0xF3 selected, so it writes 0xF4.
    script.push(Transaction::read(0x08, vec![0xF3, 0xDC, 5, 0, 0, 40, 0]));
    script.push(Transaction::write(0x08, vec![0xF4]));
    script.push(Transaction::read(0x08, vec![0xF4, 1, 0xF4, 1, 1, 0, 0]));
    // options again: the peek finds 0xF4, which shows the link lost.
    script.push(Transaction::read(0x08, vec![0xF4, 1, 0xF4, 1, 1, 0, 1]));
    script.push(Transaction::write(0x08, vec![0x33, 1]));
    script.push(Transaction::write(0x08, vec![0x33, 0]));
    // set link-timeout 500: [0x61, 0xF4, 0x01, pec]; move 50 --failsafe 200 sets it first.
    script.push(Transaction::write(0x08, vec![0x61, 0xF4, 0x01, 0x8E]));
    script.push(Transaction::write(0x08, vec![0x61, 0xC8, 0x00, 0x8C]));
    script.push(Transaction::write(0x08, vec![0x20, 150]));
    let mut s = connection(&script);
    assert_eq!(
        lines(&mut s, "diag"),
        one("diagnostics: HC0.1.0 S21 E0 B1201 U42")
    );
    assert_eq!(
        lines(&mut s, "counters").unwrap(),
        vec![
            "uptime 1.500 s, frames 40",
            "rejected: unknown code 1, wrong length 2, out of range 3, PEC 4",
            "ignored in E-stop 5, fire ignored 6, I2C timeouts 7, link losses 8, refused 9",
            "reset cause 3 (watchdog), watchdog resets 1",
        ]
    );
    assert_eq!(
        lines(&mut s, "options"),
        one("PEC mandatory on, link timeout 500 ms, arming required on, armed no, link lost no")
    );
    assert_eq!(
        lines(&mut s, "options --json"),
        one(
            r#"{"type":"options","pec_required":true,"link_timeout_ms":500,"arming_required":true,"armed":false,"link_lost":true}"#
        )
    );
    assert!(lines(&mut s, "arm").unwrap()[0].starts_with("armed"));
    assert_eq!(lines(&mut s, "disarm"), one("disarmed"));
    assert_eq!(
        lines(&mut s, "set link-timeout 500"),
        one("link-loss timeout 500 ms")
    );
    assert_eq!(
        lines(&mut s, "move 50 --failsafe 200"),
        one("Move +50 % (link-loss timeout 200 ms)")
    );
    finish(s);
}

#[test]
fn extension_commands_say_what_the_controller_lacks() {
    let mut s = connection(&v1_version_script());
    let (code, msg) = lines(&mut s, "counters").unwrap_err();
    assert_eq!(code, EXIT_PROTOCOL);
    assert!(msg.contains("plain v1 controller"), "{msg}");
    finish(s);

    // PEC and options, no arming, no link loss: nothing moves without its failsafe.
    let mut s = connection(&version_script(0x0001 | 0x0040));
    let (code, msg) = lines(&mut s, "arm").unwrap_err();
    assert_eq!(code, EXIT_PROTOCOL);
    assert!(msg.contains("lacks ARMING"), "{msg}");
    let (code, msg) = lines(&mut s, "move 50 --failsafe 500").unwrap_err();
    assert_eq!(code, EXIT_PROTOCOL);
    assert!(msg.contains("lacks LINK_LOSS"), "{msg}");
    let (code, _) = lines(&mut s, "move 12.5").unwrap_err();
    assert_eq!(code, EXIT_USAGE);
    finish(s);
}

#[test]
fn telemetry_selects_every_field_then_watches() {
    let mut script = version_script(0x01FF);
    script.push(Transaction::write(0x08, vec![0x50, 0xFF, 0x03, 0x9D]));
    let set = |uptime: u32| {
        let mut v = vec![0xE5, 0xFF, 0x03, 0x21, 0xB1, 0x04, 0, 0, 0, 0, 0];
        v.extend_from_slice(&[0xCE, 50, 1, 0xFF, 2, 9, 0]);
        v.extend_from_slice(&uptime.to_le_bytes());
        v.push(1);
        v
    };
    for up in [12_345u32, 12_845, 40] {
        script.push(Transaction::write(0x08, vec![0xE5]));
        script.push(Transaction::read(0x08, set(up)));
    }
    let mut s = connection(&script);
    let out = lines(&mut s, "telemetry --watch --count 3").unwrap();
    assert_eq!(out.len(), 4, "{out:?}");
    assert_eq!(
        out[0],
        "up    12.345 s  battery 12.01 V Ok  pos 0,0  tracks L-50 R+50  turret rot +1 elev -1  \
         gps Fix3D sats 9  last error 0  cannon ready  [CANNON_READY BATTERY_RELAY]"
    );
    assert!(out[1].starts_with("up    12.845 s"), "{out:?}");
    assert_eq!(out[2], "controller rebooted (uptime went back)");
    assert!(out[3].starts_with("up     0.040 s"), "{out:?}");
    finish(s);
}

#[test]
fn a_bus_error_is_exit_code_3_with_a_hint() {
    use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
    let mut s = connection(&[Transaction::write_read(0x08, vec![0xF0], vec![0])
        .with_error(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address))]);
    let cmd = Cli::try_parse_from(["hull", "status"]).unwrap().command;
    let mut buf = Vec::new();
    let f = s
        .run(
            &cmd,
            &mut Output {
                json: false,
                out: &mut buf,
            },
        )
        .unwrap_err();
    assert_eq!(f.code, EXIT_BUS);
    let hint = f.hint.unwrap();
    assert!(
        hint.contains("is the controller powered and wired"),
        "{hint}"
    );
    assert!(hint.contains("at 0x08"), "{hint}");
    finish(s);
}
