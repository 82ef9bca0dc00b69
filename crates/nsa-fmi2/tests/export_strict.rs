//! Strict error handling (`NSA_FMI_STRICT=1`, see `nsa_fmi2::export::instance::STRICT_ENV`):
//! every fmi2Error enters state `error`, after which only fmi2Reset, fmi2FreeInstance,
//! fmi2SetFMUstate, fmi2SetDebugLogging and the getters are accepted. By default an error the
//! layer detects before anything happened (here: an unknown value reference) leaves the
//! instance working. A test binary of its own: the variable is read by every fmi2Instantiate
//! of the process.

#[path = "fmi2/export_support/mod.rs"]
mod export_support;

use export_support::*;
use nsa_fmi2::export::instance::STRICT_ENV;
use nsa_fmi2::types::status::*;

#[test]
fn lenient_by_default_strict_on_request() {
    // Lenient: an unknown value reference is refused, the instance goes on.
    let i = Inst::initialized("lenient");
    assert_eq!(i.set_real(&[999_999], &[1.0]), fmi2Error);
    assert_eq!(
        i.step(0.0, 0.1),
        fmi2OK,
        "lenient: the instance still steps"
    );

    // Strict: the same refusal enters state error.
    std::env::set_var(STRICT_ENV, "1");
    let s = Inst::initialized("strict");
    std::env::remove_var(STRICT_ENV);
    assert_eq!(s.set_real(&[999_999], &[1.0]), fmi2Error);
    s.log.expect("the instance enters state error");
    assert_eq!(s.step(0.0, 0.1), fmi2Error);
    s.log.expect("fmi2DoStep: not allowed in state error");
    assert!(s.get_real(&[vr("x")]).is_ok(), "getters stay allowed");
    assert_eq!(unsafe { (api().fmi2Reset)(s.c) }, fmi2OK);
    assert_eq!(s.setup(0.0), fmi2OK);
    assert_eq!(s.enter(), fmi2OK);
    assert_eq!(s.exit(), fmi2OK);
    assert_eq!(s.step(0.0, 0.1), fmi2OK, "reset leads on");
    // fmi2Discard never enters error, strict or not.
    let mut n = 0;
    assert_eq!(
        unsafe {
            (api().fmi2GetIntegerStatus)(
                s.c,
                nsa_fmi2::types::fmi2StatusKind::fmi2DoStepStatus,
                &mut n,
            )
        },
        fmi2Discard
    );
    assert_eq!(s.step(0.1, 0.1), fmi2OK);
}
