//! Failures, their exit codes, and hints for the likely cause.
//!
//! | exit code | meaning |
//! |---|---|
//! | 0 | done |
//! | 1 | the controller refused or could not answer: a PEC mismatch, no response with the query's code, a capability it lacks, the cannon not ready, E-stop still latched |
//! | 2 | usage: a bad command line (clap's own errors exit 2 as well) |
//! | 3 | bus or device: the I2C device cannot be opened, or a transaction failed (no acknowledge, bus fault) |

use std::fmt;
use std::io;

use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
use hull_controller::driver::Error;
use hull_controller::wire::response::Capabilities;

/// The controller refused or could not answer (exit code 1).
pub const EXIT_PROTOCOL: u8 = 1;
/// A bad command line (exit code 2).
pub const EXIT_USAGE: u8 = 2;
/// The bus or the device failed (exit code 3).
pub const EXIT_BUS: u8 = 3;

/// What went wrong: a message, a hint for the likely cause, and the exit code.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    /// [`EXIT_PROTOCOL`], [`EXIT_USAGE`] or [`EXIT_BUS`].
    pub code: u8,
    /// The kind, as the JSON error object names it: `protocol`, `usage` or `bus`.
    pub kind: &'static str,
    /// The cause within the kind, as the JSON error object names it: `refused` (the
    /// controller answered, but not as asked: cannon not ready, E-stop latched), `pec`,
    /// `not_ready`, `unsupported`, `unexpected_response`, `too_soon` (protocol); `usage`,
    /// `invalid_input` (usage); `open`, `i2c`, `io` (bus).
    pub cause: &'static str,
    /// What happened.
    pub message: String,
    /// What to check, when there is a likely cause.
    pub hint: Option<String>,
}

impl Failure {
    /// A failure of the controller's side (exit code 1).
    pub fn protocol(message: impl Into<String>) -> Failure {
        Failure {
            code: EXIT_PROTOCOL,
            kind: "protocol",
            cause: "refused",
            message: message.into(),
            hint: None,
        }
    }

    /// A usage error (exit code 2).
    pub fn usage(message: impl Into<String>) -> Failure {
        Failure {
            code: EXIT_USAGE,
            kind: "usage",
            cause: "usage",
            message: message.into(),
            hint: None,
        }
    }

    /// A bus or device error (exit code 3).
    pub fn bus(message: impl Into<String>) -> Failure {
        Failure {
            code: EXIT_BUS,
            kind: "bus",
            cause: "io",
            message: message.into(),
            hint: None,
        }
    }

    /// The same failure with another cause (see [`Failure::cause`]).
    pub fn because(mut self, cause: &'static str) -> Failure {
        self.cause = cause;
        self
    }

    /// The same failure with a hint.
    pub fn with_hint(mut self, hint: impl Into<String>) -> Failure {
        self.hint = Some(hint.into());
        self
    }

    /// The failure as the JSON error object of the schema.
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "type": "error",
            "kind": self.kind,
            "cause": self.cause,
            "exit_code": self.code,
            "message": self.message,
            "hint": self.hint,
        })
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)?;
        if let Some(hint) = &self.hint {
            write!(f, "\n  hint: {hint}")?;
        }
        Ok(())
    }
}

/// The names of a capability word's set bits, space-separated (`(none)` for none).
pub fn capability_names(c: Capabilities) -> String {
    let names: Vec<&str> = c.iter_names().map(|(name, _)| name).collect();
    if names.is_empty() {
        "(none)".into()
    } else {
        names.join(" ")
    }
}

/// The failure of opening the I2C device `path`, with the likely cause on a Raspberry Pi.
pub fn open_failure(path: &str, e: &io::Error) -> Failure {
    let f = Failure::bus(format!("cannot open {path}: {e}")).because("open");
    match e.kind() {
        io::ErrorKind::NotFound => f.with_hint(
            "the I2C bus is not enabled: run `sudo raspi-config` → Interface Options → I2C \
             (or put `dtparam=i2c_arm=on` in /boot/firmware/config.txt) and reboot; \
             `ls /dev/i2c-*` lists the buses",
        ),
        io::ErrorKind::PermissionDenied => f.with_hint(
            "no permission: add the user to the `i2c` group (`sudo adduser $USER i2c`), \
             then log out and in again",
        ),
        _ => f,
    }
}

/// The hint for a bus error of this kind, talking to `address`.
pub fn bus_hint(kind: ErrorKind, address: u8) -> Option<String> {
    match kind {
        ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address | NoAcknowledgeSource::Unknown) => {
            Some(format!(
                "no acknowledge at {address:#04x}: is the controller powered and wired \
                 (SDA, SCL and a common GND, through a level shifter) at {address:#04x}? \
                 `i2cdetect -y 1` should show it"
            ))
        }
        ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data) => Some(format!(
            "the controller at {address:#04x} stopped acknowledging in the middle of a \
             transfer: check the wiring and that it is not resetting (power, brown-out)"
        )),
        ErrorKind::ArbitrationLoss | ErrorKind::Bus => Some(
            "bus fault: check SDA/SCL wiring, the pull-ups (to 3.3 V on the Pi's side) and \
             that no other master is driving the bus"
                .into(),
        ),
        _ => None,
    }
}

/// Turns a driver error into a failure, with a hint where the cause is likely.
pub fn driver_failure<E: embedded_hal::i2c::Error>(e: Error<E>, address: u8) -> Failure {
    match e {
        Error::I2c(bus) => {
            let kind = bus.kind();
            let f = Failure::bus(format!("I2C bus error: {kind} ({bus:?})")).because("i2c");
            match bus_hint(kind, address) {
                Some(h) => f.with_hint(h),
                None => f,
            }
        }
        Error::Pec { expected, received } => Failure::protocol(format!(
            "PEC mismatch on a response: expected {expected:#04x}, received {received:#04x}"
        ))
        .because("pec")
        .with_hint(
            "noise on the bus, or a controller that sends no PEC (built without the \
             extensions): try without --pec",
        ),
        Error::InvalidInputData => {
            Failure::usage("argument out of range, nothing sent").because("invalid_input")
        }
        Error::TooSoon { wait_ms } => Failure::protocol(format!(
            "command spacing: next transaction allowed in {wait_ms} ms"
        ))
        .because("too_soon"),
        Error::NotReady => Failure::protocol(
            "no response with the query's code: the controller had not rendered it yet, or \
             does not know the query",
        )
        .because("not_ready")
        .with_hint("try again; `hull version` tells whether it has the extensions"),
        Error::Unsupported(missing) => Failure::protocol(format!(
            "the controller lacks {} (its 0xF2 capabilities): nothing sent",
            capability_names(missing)
        ))
        .because("unsupported"),
        Error::UnexpectedResponse => Failure::protocol(
            "the response does not fit the query (another master may have selected other \
             telemetry fields)",
        )
        .because("unexpected_response"),
        other => Failure::protocol(other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_failures_name_the_likely_cause() {
        let missing = io::Error::from(io::ErrorKind::NotFound);
        let f = open_failure("/dev/i2c-1", &missing);
        assert_eq!(f.code, EXIT_BUS);
        assert!(f.message.starts_with("cannot open /dev/i2c-1"), "{f}");
        assert!(f.hint.as_deref().unwrap().contains("raspi-config"), "{f}");
        let denied = io::Error::from(io::ErrorKind::PermissionDenied);
        let f = open_failure("/dev/i2c-1", &denied);
        assert!(f.hint.as_deref().unwrap().contains("`i2c` group"), "{f}");
        let other = io::Error::from(io::ErrorKind::Interrupted);
        assert_eq!(open_failure("/dev/i2c-1", &other).hint, None);
    }

    #[test]
    fn driver_errors_map_to_exit_codes() {
        let nack = Error::I2c(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address));
        let f = driver_failure(nack, 0x08);
        assert_eq!(f.code, EXIT_BUS);
        assert!(f.hint.unwrap().contains("powered and wired"));
        let pec: Error<ErrorKind> = Error::Pec {
            expected: 1,
            received: 2,
        };
        assert_eq!(driver_failure(pec, 8).code, EXIT_PROTOCOL);
        let lacks: Error<ErrorKind> = Error::Unsupported(Capabilities::ARMING);
        let f = driver_failure(lacks, 8);
        assert_eq!(f.code, EXIT_PROTOCOL);
        assert!(f.message.contains("lacks ARMING"), "{f}");
        let range: Error<ErrorKind> = Error::InvalidInputData;
        assert_eq!(driver_failure(range, 8).code, EXIT_USAGE);
    }
}
