//! [`RawFrame`]: one received write, as the target hands it to the main loop.

use super::*;

/// One received write, as many bytes as the master sent; its first [`RawFrame::KEPT`] bytes are
/// kept, the rest counted (no longer write decodes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RawFrame {
    pub(super) bytes: [u8; MAX_FRAME],
    pub(super) len: u8,
}

impl RawFrame {
    /// The bytes a frame keeps: [`MAX_FRAME`] with the extensions, 2 in a protocol v1 build
    /// (no v1 write is longer).
    pub const KEPT: usize = if PEC { MAX_FRAME } else { 2 };

    /// A frame of these bytes (longer input is counted, not kept).
    pub fn new(bytes: &[u8]) -> RawFrame {
        let mut f = RawFrame::default();
        for &b in bytes {
            f.push(b);
        }
        f
    }

    /// Appends a byte.
    #[inline]
    pub fn push(&mut self, b: u8) {
        let len = self.len;
        if (len as usize) < Self::KEPT {
            if let Some(slot) = self.bytes.get_mut(len as usize) {
                *slot = b;
            }
        }
        // Not `saturating_add`: on AVR this compare-and-increment is half its code.
        if len != u8::MAX {
            self.len = len + 1;
        }
    }

    /// The number of bytes the master wrote (saturating at 255).
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// True for an address-only write.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The bytes kept: all of them when the frame is no longer than [`RawFrame::KEPT`].
    pub fn kept(&self) -> &[u8] {
        let n = (self.len as usize).min(Self::KEPT);
        self.bytes.get(..n).unwrap_or(&[])
    }

    /// Decodes the frame (see [`wire::decode`]); a frame longer than any the protocol defines
    /// is an unknown code or a wrong length.
    pub fn decode(&self, address: u8) -> Result<wire::Frame, wire::DecodeError> {
        // An over-long frame is unknown exactly when `wire::decode` says so of the code alone
        // (which, without the `ext` feature, includes the extension codes). One call of
        // `wire::decode` for both cases (flash).
        let long = self.len() > Self::KEPT;
        let bytes = if long {
            self.bytes.get(..1).unwrap_or(&[])
        } else {
            self.kept()
        };
        match wire::decode(address, bytes) {
            Err(wire::DecodeError::UnknownCode(c)) => Err(wire::DecodeError::UnknownCode(c)),
            r if !long => r,
            _ => Err(wire::DecodeError::WrongLength {
                code: self.bytes[0],
                len: self.len(),
            }),
        }
    }
}
