//! The two FMUs with all parameters at their defaults form a working closed loop: the robot
//! follows the default joint-sine reference (TSM closely, PD with its untuned default gains
//! loosely), i.e. the defaults are usable as they come out of the XML.

mod fmu_support;

use fmu_support::*;

fn run(law: i32) -> (f64, f64) {
    let c = Inst::new(controller(), "c");
    let p = Inst::new(plant(), "p");
    c.set_int("law", law);
    for i in [&c, &p] {
        i.setup(0.0);
        i.enter();
        i.exit();
    }
    let n = 3;
    let e = c.vrs(&names("e", n));
    let ts = 1e-3;
    let mut worst_late = 0.0f64;
    let mut worst = 0.0f64;
    for k in 0..3000 {
        let t = k as f64 * ts;
        master_step(&c, &p, n, t, ts);
        let err = c.get_reals(&e);
        for x in err {
            worst = worst.max(x.abs());
            if t > 2.0 {
                worst_late = worst_late.max(x.abs());
            }
        }
    }
    (worst, worst_late)
}

#[test]
fn defaults_give_a_stable_tracking_loop() {
    // TSM: small steady error; PD (default gains, not tuned): bounded, no divergence.
    for (law, bound) in [(0, 5e-3), (1, 0.2)] {
        let (worst, late) = run(law);
        eprintln!("law {law}: max |e| {worst:.3e}, after 2 s {late:.3e}");
        assert!(worst < 0.5, "law {law}: |e| reached {worst}");
        assert!(late < bound, "law {law}: |e| = {late} after 2 s");
    }
}
