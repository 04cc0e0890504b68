//! docs/porting.md §4: embassy-rp's `i2c_slave`, in an async task.

use embassy_rp::i2c::Instance;
use embassy_rp::i2c_slave::{Command, I2cSlave};
use hull_controller::target::{Direction, Target};

/// Bytes a read is answered with at most: the longest response and its PEC.
const OUT: usize = 33;

/// The task's loop: every transaction `slave` reports, into `target` (which the main loop
/// shares in the firmware, behind a mutex); `cut_the_motors` when a write closes that
/// decodes to Emergency Stop.
pub async fn serve<T: Instance>(
    slave: &mut I2cSlave<'_, T>,
    target: &mut Target,
    mut cut_the_motors: impl FnMut(),
) -> ! {
    // recipe begin
    loop {
        let mut buf = [0u8; 8];
        match slave.listen(&mut buf).await {
            Ok(Command::Write(n)) => {
                target.start(Direction::Write);
                for &b in buf.get(..n).unwrap_or(&[]) {
                    target.write(b);
                }
                target.stop();
            }
            Ok(Command::WriteRead(n)) => {
                target.start(Direction::Write);
                for &b in buf.get(..n).unwrap_or(&[]) {
                    target.write(b);
                }
                target.start(Direction::Read); // repeated START
                respond(slave, target).await;
            }
            Ok(Command::Read) => {
                target.start(Direction::Read);
                respond(slave, target).await;
            }
            _ => {}
        }
        if target.take_estop() {
            cut_the_motors();
        }
    }
    // recipe end
}

/// Answers the open read from the target's snapshot, then closes it.
async fn respond<T: Instance>(slave: &mut I2cSlave<'_, T>, target: &mut Target) {
    // recipe begin
    let mut out = [0u8; OUT];
    let len = target.read_remaining().min(OUT);
    for byte in out.iter_mut().take(len) {
        *byte = target.read_byte();
    }
    // Past the response the master reads 0x00, as from the target.
    slave
        .respond_and_fill(out.get(..len).unwrap_or(&[]), 0x00)
        .await
        .ok();
    target.stop();
    // recipe end
}
