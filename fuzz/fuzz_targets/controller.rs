//! Arbitrary bus events, time steps and battery readings fed to `Hull`: no panic, and the
//! E-stop invariant holds. See `hull_controller_fuzz::run`.
#![no_main]

use hull_controller_fuzz::Step;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|steps: Vec<Step>| hull_controller_fuzz::run(&steps));
