//! The wire format: command codes, frame decoding and encoding, response layouts, the status
//! byte and the PEC. Nothing here holds state.
//!
//! Every code of the protocol is one row of one table, in `code.rs`: [`Code`], [`Query`], the
//! table as data ([`Code::TABLE`]), [`decode`] and [`Command::encode`] derive from it.
//!
//! # Adding a command
//!
//! A command is one row of that table: its code, its name, v1 or extension, the type of its
//! data (which gives the range and the encoding) and the [`Command`] it makes. A command of a
//! new kind is also a new [`Command`] variant; the compiler then names every place that must
//! decide about it: the controller's dispatch, [`Command::is_actuator`] (ignored in E-stop or
//! not) and [`Command::needs_pec_when_required`]. The tests check the tables of
//! docs/protocol.md and the README against the rows. Protocol v1 is the spec's fixed set, so a
//! new command is an extension.
//!
//! # Guarantees
//!
//! No function in this module panics, on any input: decoding takes any `&[u8]` and returns a
//! typed [`Command`] or a typed [`DecodeError`]; encoders write fixed-size arrays. The fuzz
//! target `decode` (in `fuzz/`) checks this.

/// A `u8`-backed enum that keeps every byte: its named values, and a catch-all variant
/// (`$other`, documented at the call) holding any other byte; `From` both ways. Used for the
/// command codes here and for the enums of the response layouts (`response`).
macro_rules! byte_enum {
    (
        $(#[$m:meta])* pub enum $name:ident { $($(#[$vm:meta])* $variant:ident = $value:expr,)+ }
        $(#[$om:meta])* $other:ident
    ) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[cfg_attr(feature = "defmt", derive(defmt::Format))]
        #[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
        pub enum $name {
            $($(#[$vm])* $variant,)+
            $(#[$om])*
            $other(u8),
        }

        impl From<u8> for $name {
            fn from(value: u8) -> Self {
                match value {
                    $($value => $name::$variant,)+
                    other => $name::$other(other),
                }
            }
        }

        impl From<$name> for u8 {
            fn from(value: $name) -> u8 {
                match value {
                    $($name::$variant => $value,)+
                    $name::$other(other) => other,
                }
            }
        }
    };
}

mod code;
mod command;
mod decode;
mod error;
pub mod pec;
pub mod response;
mod status;
mod values;

#[cfg(not(feature = "ext"))]
pub(crate) use code::Raw;
pub use code::{Code, CodeData, CodeInfo, CodeKind, PecRule, Query};
pub use command::{Command, Encoded, Frame, LinkTimeout, Setting};
pub use decode::decode;
#[cfg(not(feature = "ext"))]
pub(crate) use decode::light_of;
#[cfg(not(feature = "ext"))]
pub(crate) use decode::{check_v1, v1_command};
pub use error::{DecodeError, ErrorCode};
pub use pec::Pec;
pub use status::Status;
pub use values::{Axis, CentiPercent, Light, LightMode, Percent, WireScale};

/// The longest write frame the protocol defines, PEC included.
pub const MAX_FRAME: usize = 4;

/// The longest response the protocol defines (0xEF), PEC excluded.
pub const MAX_RESPONSE: usize = 16;

/// PEC framing (docs/protocol.md §5, the spec's "Checksum Byte" future extension) is part of the
/// extensions: without `ext`, a frame with a PEC byte is a frame of the wrong length, and the
/// target serves no PEC byte after a response (`target`).
pub(crate) const PEC_FRAMING: bool = cfg!(feature = "ext");
