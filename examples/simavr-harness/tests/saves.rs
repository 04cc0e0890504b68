//! The TWI front end saves, before each body it calls, every call-clobbered register that body
//! (and what it calls) names: checked statically on the disassembly of every firmware build, on
//! every path, including those no emulation test reaches (`simavr_harness::saves`). The
//! emulation tests check the same at run time (a `Hull` dropped with a clobber panics).

use simavr_harness::hull::{default_elf, ext_elf, stall_elf, stall_ext_elf};
use simavr_harness::saves::check;

#[test]
fn every_twi_body_is_covered_by_its_save_list() {
    for elf in [default_elf(), stall_elf(), ext_elf(), stall_ext_elf()] {
        let bodies =
            check(&elf, "__vector_24").unwrap_or_else(|e| panic!("{}: {e}", elf.display()));
        // the six bodies of `twi_slave_interrupt!`
        assert_eq!(bodies.len(), 6, "{}: {bodies:#?}", elf.display());
        for b in &bodies {
            assert!(
                b.body.contains("__twi_slave_body"),
                "{}: the front end calls {}",
                elf.display(),
                b.body
            );
            assert!(
                b.ok(),
                "{}: {} uses {:?} but the front end saves {:?} (r1 cleared: {}); unsaved: {:?}",
                elf.display(),
                b.body,
                b.used,
                b.saved,
                b.r1_cleared,
                b.unsaved()
            );
        }
    }
}
