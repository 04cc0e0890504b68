//! Raw bytes → `wire::decode` and `RawFrame::decode`: no panic, both agree, and a decoded
//! command re-encodes to itself (with PEC, and without where its code allows). See
//! `hull_controller_fuzz::check_decode`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| hull_controller_fuzz::check_decode(data));
