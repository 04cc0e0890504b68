//! The status byte (spec §5).

bitflags::bitflags! {
    /// The status byte of 0xF0 and byte 0 of 0xEF (spec §5).
    ///
    /// All eight bits are defined, so a byte read off the bus converts with
    /// [`Status::from_bits_retain`] and loses nothing.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub struct Status: u8 {
        /// Bit 0: the cannon would fire now (docs/protocol.md §2: not firing, cooldown elapsed,
        /// not in E-stop).
        const CANNON_READY = 1 << 0;
        /// Bit 1: laser on.
        const LASER_ON = 1 << 1;
        /// Bit 2: IR emitter on.
        const IR_ON = 1 << 2;
        /// Bit 3: front lights on or blinking.
        const FRONT_LIGHT_ON = 1 << 3;
        /// Bit 4: rear lights on or blinking.
        const REAR_LIGHT_ON = 1 << 4;
        /// Bit 5: battery relay closed.
        const BATTERY_RELAY = 1 << 5;
        /// Bit 6: a fault is active or a protocol error was latched (docs/protocol.md §4).
        const ERROR_STATE = 1 << 6;
        /// Bit 7: the E-stop latch is set.
        const EMERGENCY_STOP = 1 << 7;
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for Status {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "Status({=u8:#04x})", self.bits())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bit_positions() {
        let table = [
            (Status::CANNON_READY, 0x01),
            (Status::LASER_ON, 0x02),
            (Status::IR_ON, 0x04),
            (Status::FRONT_LIGHT_ON, 0x08),
            (Status::REAR_LIGHT_ON, 0x10),
            (Status::BATTERY_RELAY, 0x20),
            (Status::ERROR_STATE, 0x40),
            (Status::EMERGENCY_STOP, 0x80),
        ];
        for (flag, bits) in table {
            assert_eq!(flag.bits(), bits);
        }
        assert_eq!(Status::all().bits(), 0xFF);
    }
}
