//! The `hull` binary end to end, over `--virtual`: exit codes, text and JSON output.

use std::io::Write;
use std::process::{Command, Output, Stdio};

use serde_json::Value;

fn hull(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hull"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("runs")
}

/// `hull ARGS shell` with `script` on stdin.
fn shell(args: &[&str], script: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_hull"))
        .args(args)
        .arg("shell")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(script.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn code(o: &Output) -> i32 {
    o.status.code().expect("exited")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

fn json_lines(o: &Output) -> Vec<Value> {
    stdout(o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect()
}

#[test]
fn help_version_and_help_per_command() {
    let o = hull(&["--help"]);
    assert_eq!(code(&o), 0);
    let text = stdout(&o);
    assert!(text.contains("Usage: hull [OPTIONS] <COMMAND>"), "{text}");
    assert!(text.contains("Exit status:"), "{text}");
    assert!(!text.contains('\x1b'), "no colours when not on a terminal");
    let o = hull(&["--version"]);
    assert_eq!(
        (code(&o), stdout(&o)),
        (0, format!("hull {}\n", env!("CARGO_PKG_VERSION")))
    );
    let o = hull(&["help", "move"]);
    assert_eq!(code(&o), 0);
    assert!(stdout(&o).contains("--failsafe <MS>"), "{}", stdout(&o));
    let o = hull(&["set", "link-timeout", "--help"]);
    assert!(stdout(&o).contains("50..=60000"), "{}", stdout(&o));
}

#[test]
fn usage_errors_exit_2() {
    for args in [
        &["move", "abc"][..],
        &["move", "101"],
        &["fire", "0"],
        &["lights", "side", "on"],
        &["--address", "0x80", "status"],
        &[],
    ] {
        let o = hull(args);
        assert_eq!(code(&o), 2, "{args:?}: {}", stderr(&o));
        assert!(o.stdout.is_empty(), "{args:?}");
    }
    let o = hull(&["move", "abc"]);
    assert!(
        stderr(&o).contains("`abc` is not a number"),
        "{}",
        stderr(&o)
    );
    // Decimals need the 16-bit command.
    let o = hull(&["--virtual", "move", "12.5"]);
    assert_eq!(code(&o), 2);
    assert!(stderr(&o).contains("--fine"), "{}", stderr(&o));
}

#[test]
fn queries_print_text_and_json() {
    let o = hull(&["--virtual", "status"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(stdout(&o), "status 0x21: CANNON_READY BATTERY_RELAY\n");
    let o = hull(&["status", "--json", "--virtual"]);
    assert_eq!(
        json_lines(&o),
        vec![serde_json::json!({
            "type": "status", "raw": 0x21, "flags": ["CANNON_READY", "BATTERY_RELAY"]
        })]
    );
    let o = hull(&["--virtual", "--json", "battery"]);
    let b = &json_lines(&o)[0];
    assert_eq!(b["type"], "battery");
    assert_eq!(b["centivolts"], 1201);
    assert_eq!(b["relay"], true);
    assert_eq!(b["status"], "Ok");
    let o = hull(&["--virtual", "--json", "version"]);
    let v = &json_lines(&o)[0];
    assert_eq!(v["extended"], true);
    assert_eq!(v["protocol"], 1);
    assert_eq!(v["capabilities"]["raw"], 0x01FF);
    for (query, ty) in [
        ("position", "position"),
        ("cannon", "cannon"),
        ("gps", "gps"),
        ("sensors", "sensors"),
        ("telemetry", "telemetry"),
        ("diag", "diagnostics"),
        ("counters", "counters"),
        ("options", "options"),
    ] {
        let o = hull(&["--virtual", query, "--json"]);
        assert_eq!(code(&o), 0, "{query}: {}", stderr(&o));
        let v = json_lines(&o);
        assert_eq!(v.len(), 1, "{query}");
        assert_eq!(v[0]["type"], ty, "{query}");
    }
    let o = hull(&["--virtual", "--json", "gps", "--precise"]);
    assert_eq!(json_lines(&o)[0]["type"], "gps_precise");
}

#[test]
fn watch_repeats_in_simulated_time() {
    let o = hull(&[
        "--virtual",
        "--json",
        "telemetry",
        "--fields",
        "uptime,battery",
        "--watch",
        "100",
        "--count",
        "4",
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let v = json_lines(&o);
    assert_eq!(v.len(), 4);
    let up: Vec<u64> = v.iter().map(|t| t["uptime_ms"].as_u64().unwrap()).collect();
    for w in up.windows(2) {
        // The watch's 100 ms plus the query's own bus and spacing time.
        assert!((100..=130).contains(&(w[1] - w[0])), "{up:?}");
    }
    assert_eq!(v[0]["fields"], serde_json::json!(["BATTERY_CV", "UPTIME"]));
    assert!(
        v[0].get("position").is_none(),
        "unselected fields are absent"
    );
}

#[test]
fn commands_report_what_they_did() {
    let o = hull(&["--virtual", "move", "50", "--failsafe", "500"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(stdout(&o), "Move +50 % (link-loss timeout 500 ms)\n");
    let o = hull(&["--virtual", "--json", "turn", "-12.34", "--fine"]);
    assert_eq!(
        json_lines(&o),
        vec![serde_json::json!({
            "type": "done", "command": "turn", "percent": -12.34, "fine": true, "failsafe_ms": null
        })]
    );
    let o = hull(&["--virtual", "--json", "lights", "front", "blink"]);
    assert_eq!(
        json_lines(&o),
        vec![serde_json::json!({
            "type": "done", "command": "lights", "which": "front", "mode": "blink"
        })]
    );
}

#[test]
fn the_failsafe_stops_a_move_when_the_master_goes_quiet() {
    // Without a failsafe the tracks keep going; with one they stop once no frame came for
    // the timeout, and the controller counts a link loss.
    let script = |failsafe: &str| {
        format!("move 100 {failsafe}\nwait 1000\nsensors\ncounters  # after the wait\n")
    };
    let o = shell(&["--virtual", "--json"], &script(""));
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let v = json_lines(&o);
    assert_eq!(v[0]["type"], "done");
    assert_eq!(v[1]["type"], "done", "wait");
    assert_eq!(v[2]["tracks"]["left"], 100, "{}", v[2]);
    assert_eq!(v[3]["link_losses"], 0);

    let o = shell(&["--virtual", "--json"], &script("--failsafe 200"));
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let v = json_lines(&o);
    assert_eq!(v[0]["failsafe_ms"], 200);
    assert_eq!(v[2]["tracks"]["left"], 0, "{}", v[2]);
    assert_eq!(v[3]["link_losses"], 1);
}

#[test]
fn the_controller_refusing_exits_1() {
    // The cannon cools down for 2 s after a shot.
    let o = shell(&["--virtual"], "fire 50\nfire 50\n");
    assert_eq!(code(&o), 1);
    assert_eq!(stdout(&o), "fired a 50 ms pulse\n");
    assert!(
        stderr(&o).contains("line 2: cannon not ready"),
        "{}",
        stderr(&o)
    );
    // With arming required and not armed, it does not fire either; armed, it does.
    let o = shell(&["--virtual"], "set arming-required on\nfire 50\n");
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    let o = shell(&["--virtual"], "set arming-required on\narm\nfire 50\n");
    assert_eq!(code(&o), 0, "{}", stderr(&o));
}

#[test]
fn pec_on_every_frame_and_pec_mandatory() {
    let o = shell(
        &["--virtual", "--json"],
        "set pec-required on\nlaser on\nstatus\ncounters\n",
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let v = json_lines(&o);
    assert!(
        v[2]["flags"]
            .as_array()
            .unwrap()
            .contains(&Value::from("LASER_ON")),
        "{}",
        v[2]
    );
    assert_eq!(v[3]["rejected"]["pec"], 0);
    let o = hull(&["--virtual", "--pec", "battery"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
}

#[test]
fn bus_errors_exit_3_and_name_the_likely_cause() {
    let o = hull(&["--virtual", "-a", "0x09", "status"]);
    assert_eq!(code(&o), 3);
    let e = stderr(&o);
    assert!(e.starts_with("hull: I2C bus error"), "{e}");
    assert!(e.contains("is the controller powered and wired"), "{e}");
    let o = hull(&["--virtual", "--json", "-a", "0x09", "status"]);
    assert_eq!(code(&o), 3);
    let err: Value = serde_json::from_str(stderr(&o).trim()).unwrap();
    assert_eq!(err["type"], "error");
    assert_eq!(err["kind"], "bus");
    assert_eq!(err["exit_code"], 3);
    assert!(err["hint"].as_str().unwrap().contains("0x09"));
    let o = hull(&["--bus", "/nonexistent/i2c-1", "status"]);
    assert_eq!(code(&o), 3);
    let e = stderr(&o);
    assert!(e.contains("cannot open /nonexistent/i2c-1"), "{e}");
    assert!(e.contains("raspi-config"), "{e}");
}

#[test]
fn shell_reports_the_failing_line() {
    let o = shell(&["--virtual"], "status\n\n  # nothing\ndance\nstatus\n");
    assert_eq!(code(&o), 2);
    assert_eq!(stdout(&o), "status 0x21: CANNON_READY BATTERY_RELAY\n");
    assert!(stderr(&o).contains("line 4:"), "{}", stderr(&o));
}
