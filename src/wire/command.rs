//! Decoded writes: [`Command`] (and the [`Setting`] and [`LinkTimeout`] it carries), the
//! [`Frame`] [`super::decode`] returns, and [`Encoded`], the bytes of a write the master sends.

use super::code::WireValue;
use super::{
    pec, response, Axis, CentiPercent, Code, CodeData, Light, LightMode, Percent, Query, MAX_FRAME,
};

/// A controller option (**ext**, docs/protocol.md §6–7), set with 0x60–0x62.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub enum Setting {
    /// 0x60: writes other than queries and `FF 00` need a valid PEC.
    PecRequired(bool),
    /// 0x61: link-loss timeout in ms, 0 = off, else 50…=60000 ([`LinkTimeout`]).
    LinkTimeout(LinkTimeout),
    /// 0x62: the cannon fires and the laser lights only while armed.
    ArmingRequired(bool),
}

/// The link-loss timeout: off, or 50…=60000 ms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LinkTimeout(u16);

impl LinkTimeout {
    /// Off (the default: a v1 master may send a setpoint once and expect it to hold).
    pub const OFF: LinkTimeout = LinkTimeout(0);
    /// The shortest timeout accepted, in ms.
    pub const MIN_MS: u16 = 50;
    /// The longest timeout accepted, in ms.
    pub const MAX_MS: u16 = 60_000;

    /// `Some` for 0 (off) and for 50…=60000 ms.
    pub const fn from_millis(ms: u16) -> Option<LinkTimeout> {
        if ms == 0 || (ms >= Self::MIN_MS && ms <= Self::MAX_MS) {
            Some(LinkTimeout(ms))
        } else {
            None
        }
    }

    /// The timeout in ms, 0 when off.
    pub const fn millis(self) -> u16 {
        self.0
    }
}

#[cfg(feature = "arbitrary")]
impl<'a> arbitrary::Arbitrary<'a> for LinkTimeout {
    fn arbitrary(u: &mut arbitrary::Unstructured<'a>) -> arbitrary::Result<Self> {
        let ms = u.int_in_range(0..=LinkTimeout::MAX_MS)?;
        Ok(LinkTimeout::from_millis(ms).unwrap_or(LinkTimeout::OFF))
    }
}

/// A decoded, checked write. It cannot hold data out of the protocol's range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub enum Command {
    /// `[]`: an address-only probe, as `i2cdetect` sends. No effect.
    Probe,
    /// `[0x00]`: the read-pointer no-op. Keeps the current selection.
    ReadPointer,
    /// A query code: selects the response of the next read.
    Select(Query),
    /// 0x20, 0x21, 0x10, 0x11: the target speed of one axis.
    Speed(Axis, Percent),
    /// 0x30: laser on or off.
    Laser(bool),
    /// 0x31: IR emitter on or off.
    Ir(bool),
    /// 0x32: fire a pulse of this many milliseconds; 0 is a no-op.
    Fire {
        /// Pulse length in ms.
        pulse_ms: u8,
    },
    /// 0x40, 0x41: a light's mode.
    Light(Light, LightMode),
    /// `0xFF 0x00`: set the E-stop latch.
    EmergencyStop,
    /// `0xFF 0x01`: clear the E-stop latch (unless a voltage fault holds it).
    Resume,
    /// 0x22, 0x23, 0x12, 0x13 (**ext**): the target speed of one axis in 0.01 %.
    Speed16(Axis, CentiPercent),
    /// 0x33 (**ext**): arm (`true`) or disarm the weapons.
    Arm(bool),
    /// 0x50 (**ext**): the fields 0xE5 returns.
    SelectTelemetry(response::TelemetryFields),
    /// 0x60–0x62 (**ext**): set an option.
    Set(Setting),
}

impl Command {
    /// True for commands that drive an actuator (those ignored in E-stop, docs/protocol.md §3).
    pub const fn is_actuator(&self) -> bool {
        // Every variant named: a new command is an actuator or not by decision, not by default.
        match self {
            Command::Speed(..)
            | Command::Speed16(..)
            | Command::Laser(_)
            | Command::Ir(_)
            | Command::Fire { .. }
            | Command::Light(..)
            | Command::Arm(true) => true,
            Command::Probe
            | Command::ReadPointer
            | Command::Select(_)
            | Command::EmergencyStop
            | Command::Resume
            | Command::Arm(false)
            | Command::SelectTelemetry(_)
            | Command::Set(_) => false,
        }
    }

    /// True for writes that need a valid PEC once the PEC-mandatory option is on: everything
    /// but probes, the read pointer, queries and `FF 00` (a stop must always get through).
    pub const fn needs_pec_when_required(&self) -> bool {
        // Every variant named, as in `is_actuator`.
        match self {
            Command::Probe | Command::ReadPointer | Command::Select(_) | Command::EmergencyStop => {
                false
            }
            Command::Speed(..)
            | Command::Laser(_)
            | Command::Ir(_)
            | Command::Fire { .. }
            | Command::Light(..)
            | Command::Resume
            | Command::Speed16(..)
            | Command::Arm(_)
            | Command::SelectTelemetry(_)
            | Command::Set(_) => true,
        }
    }

    /// True when this command's write must carry a PEC ([`Code::pec_always`]): encode it with
    /// [`Encoded::with_pec`].
    pub fn pec_always(&self) -> bool {
        self.encode()
            .as_bytes()
            .first()
            .is_some_and(|&c| Code::from(c).pec_always())
    }
}

/// The bytes of one encoded write, at most [`MAX_FRAME`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Encoded {
    buf: [u8; MAX_FRAME],
    len: u8,
}

impl Encoded {
    /// The write of a code alone.
    pub(super) fn code(code: u8) -> Encoded {
        let mut out = Encoded::default();
        out.push(code);
        out
    }

    /// The write of a code and its data: one byte, or a little-endian word
    /// ([`WireValue::DATA`]).
    pub(super) fn value<T: WireValue>(code: u8, value: T) -> Encoded {
        let mut out = Encoded::code(code);
        let [lo, hi] = value.to_wire().to_le_bytes();
        out.push(lo);
        if matches!(T::DATA, CodeData::Word) {
            out.push(hi);
        }
        out
    }

    fn push(&mut self, b: u8) {
        if let Some(slot) = self.buf.get_mut(self.len as usize) {
            *slot = b;
            self.len += 1;
        }
    }

    /// Appends the PEC of this write to `address` (docs/protocol.md §5).
    pub fn with_pec(mut self, address: u8) -> Encoded {
        let p = pec::of_write(address, self.as_bytes());
        self.push(p);
        self
    }

    /// The bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len as usize]
    }
}

/// A decoded frame: the command and whether a valid PEC byte came with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Frame {
    /// The command.
    pub command: Command,
    /// True when the frame carried a PEC byte that matched.
    pub pec: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::*;

    /// The PEC rules of commands, in either build: only the 16-bit writes, 0x50 and 0x61
    /// always carry a PEC; with PEC mandatory, every write but a probe, the read pointer, a
    /// query and `FF 00` needs one.
    #[test]
    fn pec_rules_of_commands() {
        let p = Percent::new(5).unwrap();
        let cp = CentiPercent::new(-500).unwrap();
        let timeout = LinkTimeout::from_millis(500).unwrap();
        let fields = response::TelemetryFields::STATUS;
        // (command, pec_always, needs_pec_when_required)
        let rules = [
            (Command::Probe, false, false),
            (Command::ReadPointer, false, false),
            (Command::Select(Query::Status), false, false),
            (Command::Select(Query::Telemetry), false, false),
            (Command::EmergencyStop, false, false),
            (Command::Resume, false, true),
            (Command::Speed(Axis::Move, p), false, true),
            (Command::Laser(true), false, true),
            (Command::Ir(false), false, true),
            (Command::Fire { pulse_ms: 20 }, false, true),
            (Command::Light(Light::Rear, LightMode::Blink), false, true),
            (Command::Arm(true), false, true),
            (Command::Set(Setting::PecRequired(true)), false, true),
            (Command::Set(Setting::ArmingRequired(false)), false, true),
            (Command::Speed16(Axis::Elevate, cp), true, true),
            (Command::SelectTelemetry(fields), true, true),
            (Command::Set(Setting::LinkTimeout(timeout)), true, true),
        ];
        for (c, always, when_required) in rules {
            assert_eq!(c.pec_always(), always, "{c:?}");
            assert_eq!(c.needs_pec_when_required(), when_required, "{c:?}");
        }
    }
}

/// The hand-written `Arbitrary` impls, which the fuzz targets build their inputs from: every
/// value they make is valid, and every valid value can be made.
#[cfg(all(test, feature = "arbitrary"))]
mod arbitrary_inputs {
    use super::response::TelemetryFields;
    use super::*;
    use arbitrary::{Arbitrary, Unstructured};
    use std::collections::BTreeSet;

    /// `T` made from every 1-byte (`wide` false) or 2-byte input.
    fn every<T: for<'a> Arbitrary<'a>>(wide: bool) -> impl Iterator<Item = T> {
        let n: u32 = if wide { 1 << 16 } else { 1 << 8 };
        (0..n).map(move |i| {
            let bytes = (i as u16).to_be_bytes();
            let input = if wide { &bytes[..] } else { &bytes[1..] };
            T::arbitrary(&mut Unstructured::new(input)).unwrap()
        })
    }

    #[test]
    fn percent_covers_its_range() {
        let seen: BTreeSet<i8> = every::<Percent>(false).map(|p| p.get()).collect();
        assert_eq!(seen, (-100..=100).collect());
    }

    #[test]
    fn centi_percent_covers_its_range() {
        let seen: BTreeSet<i16> = every::<CentiPercent>(true).map(|p| p.get()).collect();
        assert_eq!(seen, (-10_000..=10_000).collect());
    }

    #[test]
    fn link_timeout_covers_off_and_its_range() {
        let seen: BTreeSet<u16> = every::<LinkTimeout>(true).map(|t| t.millis()).collect();
        let valid: BTreeSet<u16> = core::iter::once(0)
            .chain(LinkTimeout::MIN_MS..=LinkTimeout::MAX_MS)
            .collect();
        assert_eq!(seen, valid);
    }

    #[test]
    fn telemetry_fields_cover_every_defined_set() {
        let seen: BTreeSet<u16> = every::<TelemetryFields>(true).map(|f| f.bits()).collect();
        assert_eq!(seen, (0..=TelemetryFields::all().bits()).collect());
    }
}
