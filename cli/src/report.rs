//! Results as text and as the JSON schema (cli/README.md, "JSON").
//!
//! Every result is one [`Report`]: a text line (or lines) for people and one JSON object with
//! a `type` member for programs. Enum values are the protocol's names (`"LiPo2S"`, `"Ok"`,
//! `"Fix3D"`, …); a value the protocol reserves is `"Reserved(n)"`.

use serde_json::{json, Map, Value};

use hull_controller::wire::response::{
    AllSensors, Battery, CountersReport, Gps, GpsPrecise, Options, Position, TelemetryReport,
    Version,
};
use hull_controller::wire::Status;

use crate::errors::capability_names;

/// One result: what a query returned, or what a command did.
#[derive(Debug, Clone, PartialEq)]
pub enum Report {
    /// 0xF0.
    Status(Status),
    /// 0xE0.
    Battery(Battery),
    /// 0xE1.
    Position(Position),
    /// 0xE2.
    Cannon(bool),
    /// 0xE3.
    Gps(Gps),
    /// 0xE4.
    GpsPrecise(GpsPrecise),
    /// 0xEF.
    Sensors(AllSensors),
    /// 0xE5.
    Telemetry(TelemetryReport),
    /// 0xF2: `None` for a plain v1 controller.
    Version(Option<Version>),
    /// 0xF1.
    Diagnostics(String),
    /// 0xF3.
    Counters(CountersReport),
    /// 0xF4.
    Options(Options),
    /// A command was sent: its name, and the text line saying what it did.
    Done {
        /// The command's name, as typed (`move`, `laser`, `set link-timeout`, …).
        command: String,
        /// What it did, for people.
        text: String,
        /// The command's arguments, as JSON members.
        args: Map<String, Value>,
    },
    /// Something worth knowing that is not a result (e.g. the controller rebooted).
    Notice(String),
}

/// The set flags of a status byte, by name.
pub fn status_names(s: Status) -> Vec<&'static str> {
    s.iter_names().map(|(name, _)| name).collect()
}

fn flags_text(s: Status) -> String {
    let names = status_names(s);
    if names.is_empty() {
        "(none)".into()
    } else {
        names.join(" ")
    }
}

fn status_json(s: Status) -> Value {
    json!({ "raw": s.bits(), "flags": status_names(s) })
}

fn volts(cv: u16) -> String {
    format!("{}.{:02} V", cv / 100, cv % 100)
}

fn name(v: impl std::fmt::Debug) -> String {
    format!("{v:?}")
}

/// The name of a 0xF3 reset cause.
pub fn reset_cause_name(cause: u8) -> &'static str {
    match cause {
        0 => "power-on",
        1 => "external",
        2 => "brown-out",
        3 => "watchdog",
        _ => "unknown",
    }
}

fn on_off(b: bool) -> &'static str {
    if b {
        "on"
    } else {
        "off"
    }
}

fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

impl Report {
    /// The text for people.
    pub fn text(&self) -> String {
        match self {
            Report::Status(s) => format!("status {:#04x}: {}", s.bits(), flags_text(*s)),
            Report::Battery(b) => format!(
                "battery {} ({:?}), relay {}, {:?}",
                volts(b.centivolts),
                b.kind,
                if b.relay { "closed" } else { "open" },
                b.status
            ),
            Report::Position(p) => format!("position x {} y {}", p.x, p.y),
            Report::Cannon(ready) => {
                if *ready {
                    "cannon ready".into()
                } else {
                    "cannon not ready".into()
                }
            }
            Report::Gps(g) => format!(
                "gps lat {:.2}° lon {:.2}° alt {} m, {:?}, {} satellites",
                f64::from(g.lat_centideg) / 100.0,
                f64::from(g.lon_centideg) / 100.0,
                g.alt_m,
                g.fix,
                g.satellites
            ),
            Report::GpsPrecise(g) => format!(
                "gps lat {:.7}° lon {:.7}° alt {:.3} m, {:?}, {} satellites",
                f64::from(g.lat_e7) / 1e7,
                f64::from(g.lon_e7) / 1e7,
                f64::from(g.alt_mm) / 1000.0,
                g.fix,
                g.satellites
            ),
            Report::Sensors(a) => format!(
                "seq {:3}  battery {} {:?}  pos {},{}  tracks L{:+} R{:+}  turret rot {:+} elev {:+}  gps {:?} sats {}  last error {}  [{}]",
                a.sequence,
                volts(a.battery_centivolts),
                a.battery_status,
                a.position.x,
                a.position.y,
                a.left,
                a.right,
                a.rotate,
                a.elevate,
                a.fix,
                a.satellites,
                a.last_error,
                flags_text(a.status),
            ),
            Report::Telemetry(t) => telemetry_text(t),
            Report::Version(Some(v)) => format!(
                "firmware {}.{}.{}, protocol {}, capabilities {:#06x}: {}",
                v.major,
                v.minor,
                v.patch,
                v.protocol,
                v.capabilities.bits(),
                capability_names(v.capabilities)
            ),
            Report::Version(None) => {
                "no answer to 0xF2: a plain v1 controller (protocol v1 only, no extensions)".into()
            }
            Report::Diagnostics(text) => format!("diagnostics: {text}"),
            Report::Counters(c) => [
                format!(
                    "uptime {}.{:03} s, frames {}",
                    c.uptime_ms / 1000,
                    c.uptime_ms % 1000,
                    c.frames
                ),
                format!(
                    "rejected: unknown code {}, wrong length {}, out of range {}, PEC {}",
                    c.rejected[0], c.rejected[1], c.rejected[2], c.rejected[3]
                ),
                format!(
                    "ignored in E-stop {}, fire ignored {}, I2C timeouts {}, link losses {}, refused {}",
                    c.ignored_in_estop, c.fire_ignored, c.bus_timeouts, c.link_losses, c.refused
                ),
                format!(
                    "reset cause {} ({}), watchdog resets {}",
                    c.reset_cause,
                    reset_cause_name(c.reset_cause),
                    c.watchdog_resets
                ),
            ]
            .join("\n"),
            Report::Options(o) => format!(
                "PEC mandatory {}, link timeout {}, arming required {}, armed {}, link lost {}",
                on_off(o.pec_required),
                match o.link_timeout_ms {
                    0 => "off".to_string(),
                    ms => format!("{ms} ms"),
                },
                on_off(o.arming_required),
                yes_no(o.armed),
                yes_no(o.link_lost),
            ),
            Report::Done { text, .. } => text.clone(),
            Report::Notice(text) => text.clone(),
        }
    }

    /// The JSON object (see cli/README.md, "JSON").
    pub fn json(&self) -> Value {
        match self {
            Report::Status(s) => json!({
                "type": "status",
                "raw": s.bits(),
                "flags": status_names(*s),
            }),
            Report::Battery(b) => json!({
                "type": "battery",
                "centivolts": b.centivolts,
                "kind": name(b.kind),
                "relay": b.relay,
                "status": name(b.status),
            }),
            Report::Position(p) => json!({ "type": "position", "x": p.x, "y": p.y }),
            Report::Cannon(ready) => json!({ "type": "cannon", "ready": ready }),
            Report::Gps(g) => json!({
                "type": "gps",
                "lat_centideg": g.lat_centideg,
                "lon_centideg": g.lon_centideg,
                "alt_m": g.alt_m,
                "fix": name(g.fix),
                "satellites": g.satellites,
            }),
            Report::GpsPrecise(g) => json!({
                "type": "gps_precise",
                "lat_e7": g.lat_e7,
                "lon_e7": g.lon_e7,
                "alt_mm": g.alt_mm,
                "fix": name(g.fix),
                "satellites": g.satellites,
            }),
            Report::Sensors(a) => json!({
                "type": "sensors",
                "status": status_json(a.status),
                "battery_centivolts": a.battery_centivolts,
                "battery_status": name(a.battery_status),
                "position": { "x": a.position.x, "y": a.position.y },
                "tracks": { "left": a.left, "right": a.right },
                "turret": { "rotate": a.rotate, "elevate": a.elevate },
                "gps": { "fix": name(a.fix), "satellites": a.satellites },
                "last_error": a.last_error,
                "sequence": a.sequence,
            }),
            Report::Telemetry(t) => telemetry_json(t),
            Report::Version(Some(v)) => json!({
                "type": "version",
                "extended": true,
                "firmware": format!("{}.{}.{}", v.major, v.minor, v.patch),
                "protocol": v.protocol,
                "capabilities": {
                    "raw": v.capabilities.bits(),
                    "names": v.capabilities.iter_names().map(|(n, _)| n).collect::<Vec<_>>(),
                },
            }),
            Report::Version(None) => json!({ "type": "version", "extended": false }),
            Report::Diagnostics(text) => json!({ "type": "diagnostics", "text": text }),
            Report::Counters(c) => json!({
                "type": "counters",
                "uptime_ms": c.uptime_ms,
                "frames": c.frames,
                "rejected": {
                    "unknown_code": c.rejected[0],
                    "wrong_length": c.rejected[1],
                    "out_of_range": c.rejected[2],
                    "pec": c.rejected[3],
                },
                "ignored_in_estop": c.ignored_in_estop,
                "fire_ignored": c.fire_ignored,
                "bus_timeouts": c.bus_timeouts,
                "link_losses": c.link_losses,
                "refused": c.refused,
                "reset_cause": c.reset_cause,
                "reset_cause_name": reset_cause_name(c.reset_cause),
                "watchdog_resets": c.watchdog_resets,
            }),
            Report::Options(o) => json!({
                "type": "options",
                "pec_required": o.pec_required,
                "link_timeout_ms": o.link_timeout_ms,
                "arming_required": o.arming_required,
                "armed": o.armed,
                "link_lost": o.link_lost,
            }),
            Report::Done { command, args, .. } => {
                let mut m = Map::new();
                m.insert("type".into(), json!("done"));
                m.insert("command".into(), json!(command));
                for (k, v) in args {
                    m.insert(k.clone(), v.clone());
                }
                Value::Object(m)
            }
            Report::Notice(text) => json!({ "type": "notice", "message": text }),
        }
    }
}

fn telemetry_text(t: &TelemetryReport) -> String {
    let mut parts = Vec::new();
    if let Some(ms) = t.uptime_ms {
        parts.push(format!("up {:5}.{:03} s", ms / 1000, ms % 1000));
    }
    match (t.battery_centivolts, t.battery_status) {
        (Some(cv), Some(s)) => parts.push(format!("battery {} {s:?}", volts(cv))),
        (Some(cv), None) => parts.push(format!("battery {}", volts(cv))),
        (None, Some(s)) => parts.push(format!("battery {s:?}")),
        (None, None) => {}
    }
    if let Some(p) = t.position {
        parts.push(format!("pos {},{}", p.x, p.y));
    }
    if let Some([l, r]) = t.tracks {
        parts.push(format!("tracks L{l:+} R{r:+}"));
    }
    if let Some([rot, elev]) = t.turret {
        parts.push(format!("turret rot {rot:+} elev {elev:+}"));
    }
    if let Some((fix, sats)) = t.gps_fix {
        parts.push(format!("gps {fix:?} sats {sats}"));
    }
    if let Some(e) = t.last_error {
        parts.push(format!("last error {e}"));
    }
    if let Some(ready) = t.cannon_ready {
        parts.push(format!(
            "cannon {}",
            if ready { "ready" } else { "not ready" }
        ));
    }
    if let Some(st) = t.status {
        parts.push(format!("[{}]", flags_text(st)));
    }
    parts.join("  ")
}

fn telemetry_json(t: &TelemetryReport) -> Value {
    let mut m = Map::new();
    m.insert("type".into(), json!("telemetry"));
    m.insert(
        "fields".into(),
        json!(t.fields.iter_names().map(|(n, _)| n).collect::<Vec<_>>()),
    );
    if let Some(s) = t.status {
        m.insert("status".into(), status_json(s));
    }
    if let Some(cv) = t.battery_centivolts {
        m.insert("battery_centivolts".into(), json!(cv));
    }
    if let Some(s) = t.battery_status {
        m.insert("battery_status".into(), json!(name(s)));
    }
    if let Some(p) = t.position {
        m.insert("position".into(), json!({ "x": p.x, "y": p.y }));
    }
    if let Some([l, r]) = t.tracks {
        m.insert("tracks".into(), json!({ "left": l, "right": r }));
    }
    if let Some([rot, elev]) = t.turret {
        m.insert("turret".into(), json!({ "rotate": rot, "elevate": elev }));
    }
    if let Some((fix, sats)) = t.gps_fix {
        m.insert(
            "gps".into(),
            json!({ "fix": name(fix), "satellites": sats }),
        );
    }
    if let Some(e) = t.last_error {
        m.insert("last_error".into(), json!(e));
    }
    if let Some(ms) = t.uptime_ms {
        m.insert("uptime_ms".into(), json!(ms));
    }
    if let Some(c) = t.cannon_ready {
        m.insert("cannon_ready".into(), json!(c));
    }
    Value::Object(m)
}
