//! Why a write was rejected: [`DecodeError`], and the [`ErrorCode`] it is reported as.

use core::fmt;

/// Why a write was rejected (docs/protocol.md §1, §2, §5). Each maps to an [`ErrorCode`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum DecodeError {
    /// Byte 0 is no code of this protocol.
    UnknownCode(u8),
    /// The frame's length is wrong for its code.
    WrongLength {
        /// The code.
        code: u8,
        /// The frame's length in bytes.
        len: usize,
    },
    /// The data byte is outside the code's range.
    OutOfRange {
        /// The code.
        code: u8,
        /// The rejected data: the data byte, or the little-endian 16-bit value.
        data: u16,
    },
    /// The write carried no PEC where one is required (**ext**): the PEC-mandatory option is
    /// on, or the code has 16-bit data ([`Code::pec_always`](super::Code::pec_always)).
    PecMissing {
        /// The code.
        code: u8,
    },
    /// The PEC byte did not match.
    PecMismatch {
        /// The PEC computed over the frame.
        expected: u8,
        /// The PEC byte received.
        received: u8,
    },
}

impl DecodeError {
    /// The error code reported in byte 14 of 0xEF (docs/protocol.md §4).
    pub const fn code(&self) -> ErrorCode {
        match self {
            DecodeError::UnknownCode(_) => ErrorCode::UnknownCode,
            DecodeError::WrongLength { .. } => ErrorCode::WrongLength,
            DecodeError::OutOfRange { .. } => ErrorCode::OutOfRange,
            DecodeError::PecMismatch { .. } | DecodeError::PecMissing { .. } => {
                ErrorCode::PecMismatch
            }
        }
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::UnknownCode(c) => write!(f, "unknown command code {c:#04x}"),
            DecodeError::WrongLength { code, len } => {
                write!(f, "wrong frame length {len} for code {code:#04x}")
            }
            DecodeError::OutOfRange { code, data } => {
                write!(f, "data {data} out of range for code {code:#04x}")
            }
            DecodeError::PecMissing { code } => {
                write!(f, "PEC required but missing on code {code:#04x}")
            }
            DecodeError::PecMismatch { expected, received } => {
                write!(
                    f,
                    "PEC mismatch: expected {expected:#04x}, received {received:#04x}"
                )
            }
        }
    }
}

impl core::error::Error for DecodeError {}

/// The error codes of docs/protocol.md §4 (0xEF byte 14).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(u8)]
pub enum ErrorCode {
    /// 0: none since reset.
    #[default]
    None = 0,
    /// 1: unknown command code.
    UnknownCode = 1,
    /// 2: wrong frame length.
    WrongLength = 2,
    /// 3: data out of range.
    OutOfRange = 3,
    /// 4: PEC mismatch.
    PecMismatch = 4,
    /// 5: voltage fault.
    VoltageFault = 5,
    /// 6: I2C timeout.
    I2cTimeout = 6,
    /// 7: watchdog reset.
    WatchdogReset = 7,
}

impl ErrorCode {
    /// The code for a byte, `None` for values docs/protocol.md does not define.
    pub const fn from_raw(raw: u8) -> Option<ErrorCode> {
        Some(match raw {
            0 => ErrorCode::None,
            1 => ErrorCode::UnknownCode,
            2 => ErrorCode::WrongLength,
            3 => ErrorCode::OutOfRange,
            4 => ErrorCode::PecMismatch,
            5 => ErrorCode::VoltageFault,
            6 => ErrorCode::I2cTimeout,
            7 => ErrorCode::WatchdogReset,
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_codes_from_raw() {
        for raw in 0..=u8::MAX {
            match ErrorCode::from_raw(raw) {
                Some(e) => assert_eq!(e as u8, raw),
                None => assert!(raw > 7, "{raw}"),
            }
        }
        assert_eq!(ErrorCode::from_raw(4), Some(ErrorCode::PecMismatch));
    }

    #[test]
    fn decode_errors_print() {
        use std::string::ToString;
        assert_eq!(
            DecodeError::UnknownCode(0x77).to_string(),
            "unknown command code 0x77"
        );
        assert_eq!(
            DecodeError::OutOfRange {
                code: 0x20,
                data: 201
            }
            .to_string(),
            "data 201 out of range for code 0x20"
        );
        assert_eq!(
            DecodeError::PecMismatch {
                expected: 0x0A,
                received: 0xB0
            }
            .to_string(),
            "PEC mismatch: expected 0x0a, received 0xb0"
        );
    }
}
