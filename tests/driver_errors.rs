//! The driver's errors: what each bus error kind reads as, the HAL's error kept, and a
//! write the controller refuses (a NACK of a data byte) that the caller sends again.

use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
use hull_controller::driver::{Error, HullController};
use hull_controller::wire::Percent;

mod common;
use common::code::*;
use common::ADDR;

const DATA_NACK: ErrorKind = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data);
const ADDRESS_NACK: ErrorKind = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address);
const UNKNOWN_NACK: ErrorKind = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Unknown);

#[test]
fn a_refused_write_is_reported_as_refused_and_succeeds_when_sent_again() {
    let mut d = HullController::new(Mock::new(&[
        Transaction::write(ADDR, vec![TRACKS_MOVE, 150]).with_error(DATA_NACK),
        Transaction::write(ADDR, vec![TRACKS_MOVE, 150]),
    ]));
    let speed = Percent::new(50).unwrap();
    let e = d.tracks_move(speed).unwrap_err();
    assert_eq!(e, Error::I2c(DATA_NACK));
    assert!(e.is_refused());
    assert_eq!(e.bus_error(), Some(&DATA_NACK));
    assert!(e.to_string().contains("refused"), "{e}");
    // The caller's retry: the same bytes again, accepted.
    assert_eq!(d.tracks_move(speed), Ok(()));
    d.destroy().done();
}

#[test]
fn only_a_data_nack_is_a_refusal() {
    let mut d = HullController::new(Mock::new(&[
        Transaction::write(ADDR, vec![LASER, 1]).with_error(ADDRESS_NACK),
        Transaction::write(ADDR, vec![LASER, 1]).with_error(UNKNOWN_NACK),
        Transaction::write_read(ADDR, vec![GET_STATUS], vec![0]).with_error(ErrorKind::Bus),
    ]));
    let address = d.laser(true).unwrap_err();
    assert!(!address.is_refused());
    assert_eq!(address.bus_error(), Some(&ADDRESS_NACK));
    assert!(!d.laser(true).unwrap_err().is_refused());
    assert!(!d.status().unwrap_err().is_refused());
    d.destroy().done();
    for e in [
        Error::<ErrorKind>::InvalidInputData,
        Error::Pec {
            expected: 1,
            received: 2,
        },
        Error::TooSoon { wait_ms: 3 },
        Error::NotReady,
        Error::UnexpectedResponse,
    ] {
        assert!(!e.is_refused(), "{e:?}");
        assert_eq!(e.bus_error(), None, "{e:?}");
    }
}

#[test]
fn each_bus_error_kind_reads_as_what_it_means() {
    let cases: [(ErrorKind, &str); 7] = [
        (
            ADDRESS_NACK,
            "no acknowledge of the controller's address (0x08 unless configured otherwise): \
             is the controller powered and wired?",
        ),
        (DATA_NACK, "refused a data byte"),
        (
            UNKNOWN_NACK,
            "no acknowledge from the controller: is it powered and wired?",
        ),
        (
            ErrorKind::Bus,
            "check SDA, SCL, the pull-ups and the common ground",
        ),
        (ErrorKind::ArbitrationLoss, "arbitration lost"),
        (ErrorKind::Overrun, "overrun"),
        (ErrorKind::Other, "I2C bus error of no known kind (Other)"),
    ];
    for (kind, text) in cases {
        let shown = Error::I2c(kind).to_string();
        assert!(shown.contains(text), "{kind:?}: {shown:?} lacks {text:?}");
        // Never the Debug text of the kind alone, as before a kind was named.
        assert_ne!(shown, format!("I2C bus error: {kind:?}"));
    }
}

/// A HAL's own error type: its kind names the message, its Debug text is kept for `Other`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct LinuxLike {
    errno: i32,
}

impl embedded_hal::i2c::Error for LinuxLike {
    fn kind(&self) -> ErrorKind {
        match self.errno {
            6 => ADDRESS_NACK,
            19 => DATA_NACK,
            _ => ErrorKind::Other,
        }
    }
}

#[test]
fn a_hal_error_is_named_by_its_kind_and_kept() {
    let enxio = Error::I2c(LinuxLike { errno: 6 });
    assert!(enxio
        .to_string()
        .contains("is the controller powered and wired?"));
    assert!(!enxio.to_string().contains("errno"), "{enxio}");
    assert_eq!(enxio.bus_error().map(|e| e.errno), Some(6));
    assert!(Error::I2c(LinuxLike { errno: 19 }).is_refused());
    let remote = Error::I2c(LinuxLike { errno: 121 });
    assert!(!remote.is_refused());
    assert!(
        remote.to_string().contains("LinuxLike { errno: 121 }"),
        "{remote}"
    );
    let dynamic: &dyn core::error::Error = &remote;
    assert!(dynamic.source().is_none());
}
