//! The TWI front end's side of the register-save contracts, and the compiler's, checked
//! statically on the disassembly of every firmware build, on every path, including those no
//! emulation test reaches (`simavr_harness::saves`): the front end changes nothing but r24 and
//! r25 (given back before each body) and no SREG flag; it jumps into `extern "avr-interrupt"`
//! bodies, whose prologues save every register they use, and calls its `extern "C"` body with
//! every register the C ABI lets it change saved. The emulation tests check the same at run
//! time (a `Hull` dropped with a clobber panics).

use simavr_harness::hull::{default_elf, ext_elf, stall_elf, stall_ext_elf};
use simavr_harness::saves::{check, front_end_faults, Entry};

#[test]
fn every_twi_body_is_entered_under_its_contract() {
    for elf in [default_elf(), stall_elf(), ext_elf(), stall_ext_elf()] {
        let faults = front_end_faults(&elf, "__vector_24")
            .unwrap_or_else(|e| panic!("{}: {e}", elf.display()));
        assert!(faults.is_empty(), "{}: {faults:#?}", elf.display());
        let bodies =
            check(&elf, "__vector_24").unwrap_or_else(|e| panic!("{}: {e}", elf.display()));
        // the three bodies of `twi_slave_interrupt!`: two jumped into, one called
        let jumps = bodies.iter().filter(|b| b.entry == Entry::Jump).count();
        let calls = bodies.iter().filter(|b| b.entry == Entry::Call).count();
        assert_eq!((jumps, calls), (2, 1), "{}: {bodies:#?}", elf.display());
        for b in &bodies {
            assert!(
                b.body.contains("__twi_slave_body"),
                "{}: the front end enters {}",
                elf.display(),
                b.body
            );
            assert!(
                b.ok(),
                "{}: {} ({:?}) uses {:?}, saved {:?} (r1 cleared: {}, SREG saved: {}, handed \
                 back: {}, reti: {}); unsaved: {:?}",
                elf.display(),
                b.body,
                b.entry,
                b.used,
                b.saved,
                b.r1_cleared,
                b.sreg_saved,
                b.handed_back,
                b.returns_reti,
                b.unsaved()
            );
        }
    }
}
