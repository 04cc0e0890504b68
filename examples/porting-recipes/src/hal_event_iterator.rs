//! docs/porting.md §3: rp2040-hal's I2C peripheral mode (`I2C::new_peripheral_event_iterator`),
//! drained in the I2C interrupt.

use core::ops::Deref;

use hull_controller::target::{Direction, Target};
use rp2040_hal::i2c::peripheral::Event;
use rp2040_hal::i2c::{Peripheral, I2C};
use rp2040_hal::pac::i2c0::RegisterBlock;

/// What the interrupt keeps between its runs: the HAL reports a START before it knows the
/// direction, so the direction comes with the first transfer.
#[derive(Default)]
pub struct Pending {
    /// A START was seen; the next transfer tells its direction.
    pub start: bool,
}

/// One run of the I2C interrupt: every event the HAL has, into `target`; `cut_the_motors`
/// when a write closes that decodes to Emergency Stop.
pub fn on_i2c_interrupt<T, P>(
    i2c: &mut I2C<T, P, Peripheral>,
    target: &mut Target,
    pending: &mut Pending,
    mut cut_the_motors: impl FnMut(),
) where
    T: Deref<Target = RegisterBlock>,
{
    let pending_start = &mut pending.start;
    // recipe begin
    while let Some(event) = i2c.next_event() {
        match event {
            Event::Start => *pending_start = true,
            Event::Restart => target.start(Direction::Read), // the read of a write-then-read
            Event::TransferWrite => {
                if core::mem::take(pending_start) {
                    target.start(Direction::Write);
                }
                for byte in &mut *i2c {
                    target.write(byte);
                }
            }
            Event::TransferRead => {
                if core::mem::take(pending_start) {
                    target.start(Direction::Read);
                }
                // The master waits (SCL held) until the first byte is in the TX FIFO.
                let first = target.peek_read();
                if i2c.write(&[first]) == 1 {
                    target.advance_read();
                }
            }
            Event::Stop => target.stop(),
        }
        // A write closes at a STOP or at the repeated START of a write-then-read.
        if target.take_estop() {
            cut_the_motors();
        }
    }
    // recipe end
}
