//! The event-locating RK4 (`integrate::rk4_events`, `Integrator::Rk4Events`): its order
//! between events, where it puts the events, that every call is bounded, and that it is
//! deterministic. Each test names the injected bug that makes it fail.

use nsa_plant::integrate::{max_evaluations, rk4, rk4_events, EventSettings, Fallback, Integrator};
use nsa_plant::{Plant, PlantInputs, PlantParams};

const ONE: EventSettings = EventSettings {
    segments: 1,
    max_events: 8,
    fallback_substeps: 4,
    fine_substeps: 1,
};

/// ẋ = v, v̇ = −x − c|v|: smooth except at v = 0, where v̈ jumps by 2c|v̇| (damped for v > 0,
/// anti-damped for v < 0).
fn kinked(_t: f64, x: &[f64; 2], dx: &mut [f64; 2]) {
    dx[0] = x[1];
    dx[1] = -x[0] - 0.5 * x[1].abs();
}

fn velocity(x: &[f64; 2]) -> [f64; 1] {
    [x[1]]
}

/// x(T) from x0 in macro steps of H, by the event integrator or (events = false) plain RK4.
fn kinked_run(h: f64, t_end: f64, events: bool) -> [f64; 2] {
    let n = (t_end / h).round() as usize;
    let mut x = [1.0, 0.3];
    for k in 0..n {
        let t = k as f64 * h;
        if events {
            rk4_events(kinked, velocity, [true], |_| false, t, &mut x, h, ONE);
        } else {
            rk4(kinked, t, &mut x, h, 1);
        }
    }
    x
}

/// Between events the method keeps RK4's order: over 6 s with three zero crossings of v, the
/// error against a reference with a 16× finer step than the finest falls by at least 2^3.3
/// per halving of the macro step over four halvings (0.2 → 0.0125; order 4 gives 2^4; 3.7
/// measured), while plain RK4 across the same kinks falls by less than 2^2.5 (1.8 measured),
/// which shows that the test can tell. Mutant: no restart at the event (the event branch
/// `Some((theta, j)) if theta < 1.0` taking the full step instead) is plain RK4 and fails.
#[test]
fn order_four_across_kinks_with_events_two_without() {
    let t_end = 6.0;
    let reference = kinked_run(0.0125 / 16.0, t_end, true);
    let err = |h: f64, ev: bool| {
        let x = kinked_run(h, t_end, ev);
        (x[0] - reference[0]).abs().max((x[1] - reference[1]).abs())
    };
    let order = |ev: bool| (err(0.2, ev) / err(0.0125, ev)).log2() / 4.0;
    let (with, without) = (order(true), order(false));
    assert!(with > 3.3, "order with events {with}");
    assert!(
        without < 2.5,
        "order of plain RK4 across the kinks {without}"
    );
    assert!(err(0.05, true) < err(0.05, false) / 100.0);
}

/// The event of one step sits at the switching instant to 10⁻⁵ of the step (10⁻⁶ measured),
/// for steps of 0.4 down to 0.025 that each contain one zero crossing of v: the instant by
/// bisection (60 halvings) on v(t) integrated with 2 000 RK4 substeps from the step's start.
/// The restart is just past it. Mutant: no Newton refinement (`NEWTON_CORRECTIONS = 0`, the
/// instant of the continuous extension alone, whose stages straddle the kink) is 5·10⁻⁴ of
/// the step off at 0.025 and fails.
#[test]
fn event_is_located_at_the_switching_instant() {
    for dt in [0.4, 0.2, 0.1, 0.05, 0.025] {
        let ts = 0.27 - 0.4 * dt;
        let mut x0 = [1.0, 0.3];
        rk4(kinked, 0.0, &mut x0, ts, 20_000);
        let mut x = x0;
        let stats = rk4_events(kinked, velocity, [true], |_| false, ts, &mut x, dt, ONE);
        assert_eq!(stats.events, 1, "{stats:?}");
        let located = stats.first_event.expect("an event");
        let v_at = |t: f64| {
            let mut y = x0;
            rk4(kinked, ts, &mut y, t - ts, 2000);
            y[1]
        };
        let (mut a, mut b) = (ts, ts + dt);
        assert!(v_at(a) > 0.0 && v_at(b) < 0.0);
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if v_at(m) > 0.0 {
                a = m;
            } else {
                b = m;
            }
        }
        let exact = 0.5 * (a + b);
        assert!(
            (located - exact).abs() < 1e-5 * dt,
            "step {dt}: located {located} vs bisection {exact}: {:e} of the step",
            (located - exact).abs() / dt
        );
    }
}

/// Adversarial inputs end, within the stated bound of evaluations: a velocity that touches
/// zero without changing sign (x = (t − ½)², a double root: no event), one that crosses twice
/// within a step (a graze: integrated through), three functions with about 950 sign changes
/// in the step, one whose sign flips at every evaluation (an event in every trial: falls
/// back after `max_events`, with the reason; also while always "in the band"), and NaN
/// switching values (no event). Mutant: removing the `events == set.max_events` check leaves
/// the flipping function to the trial limit, which reports `TooManyTrials` after 2·(8+1+2)
/// trials and fails the event count and the reason.
#[test]
fn every_call_is_bounded_on_adversarial_inputs() {
    let bound = max_evaluations(&ONE);
    let parabola = |t: f64, _x: &[f64; 1], dx: &mut [f64; 1]| dx[0] = 2.0 * (t - 0.5);
    for x0 in [0.25, 0.25 - 1e-18, 0.25 - 1e-3] {
        let mut x = [x0];
        let s = rk4_events(
            parabola,
            |x: &[f64; 1]| [x[0]],
            [true],
            |_| false,
            0.0,
            &mut x,
            1.0,
            ONE,
        );
        assert!(s.evaluations <= bound, "{s:?}");
        assert!(
            x[0].is_finite() && (x[0] - (x0 - 0.25 + 0.25)).abs() < 1e-12,
            "{x:?}"
        );
    }
    // Three switching functions sin(1000 x + 2.1 m) of x = t: about 950 sign changes in the
    // step, each found by a trial step from the last one.
    let clock = |_t: f64, _x: &[f64; 1], dx: &mut [f64; 1]| dx[0] = 1.0;
    let phases =
        |x: &[f64; 1]| std::array::from_fn::<f64, 3, _>(|m| (1000.0 * x[0] + 2.1 * m as f64).sin());
    let mut x = [0.002];
    let s = rk4_events(
        clock,
        phases,
        [true; 3],
        |_| false,
        0.0,
        &mut x,
        1.0015,
        ONE,
    );
    assert!(s.evaluations <= bound, "{s:?} > {bound}");
    assert!((x[0] - 1.0035).abs() < 1e-12, "{x:?}");
    // A switching function whose sign flips at every evaluation: an event in every trial
    // step, until the segment falls back.
    let calls = std::cell::Cell::new(0u64);
    let flip = |_: &[f64; 1]| {
        calls.set(calls.get() + 1);
        let v = if calls.get().is_multiple_of(2) {
            1.0
        } else {
            -1.0
        };
        [v, v]
    };
    let mut x = [0.002];
    let s = rk4_events(clock, flip, [true; 2], |_| false, 0.0, &mut x, 1.0015, ONE);
    assert_eq!(s.events, ONE.max_events, "{s:?}");
    assert_eq!(s.fallback, Some(Fallback::TooManyEvents), "{s:?}");
    assert!(s.evaluations <= bound, "{s:?} > {bound}");
    assert!((x[0] - 1.0035).abs() < 1e-12, "{x:?}");
    // The band refinement cannot loop either: always "in the band".
    let mut x = [0.002];
    let fine = EventSettings {
        fine_substeps: 1000,
        ..ONE
    };
    let s = rk4_events(clock, flip, [true; 2], |_| true, 0.0, &mut x, 1.0015, fine);
    assert!(s.evaluations <= max_evaluations(&fine), "{s:?}");
    assert!((x[0] - 1.0035).abs() < 1e-12, "{x:?}");
    // NaN switching values: no sign, no event.
    let mut x = [1.0, 0.3];
    let s = rk4_events(
        kinked,
        |_: &[f64; 2]| [f64::NAN],
        [true],
        |_| false,
        0.0,
        &mut x,
        0.4,
        ONE,
    );
    assert_eq!((s.events, s.evaluations), (0, 4));
}

fn robot() -> PlantParams {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/robot-3dof.toml"),
    )
    .expect("robot model");
    let mut p = PlantParams::from_toml_str(&text, "robot-3dof.toml").expect("parse");
    p.set_integrator(Integrator::RK4_EVENTS);
    p
}

/// 2 000 steps of the robot under a torque that reverses every joint's motor many times.
fn robot_run(p: &PlantParams) -> (Vec<u64>, usize) {
    let mut plant = Plant::new(p).expect("plant");
    plant
        .set_rest_configuration(0.0, &[0.0, 0.2, 0.1])
        .expect("rest");
    let mut events = 0;
    for k in 0..2000 {
        let t = k as f64 * 1e-3;
        let u = PlantInputs {
            motor_torque: [
                0.05 * (7.0 * t).sin(),
                0.08 * (5.0 * t).cos(),
                0.04 * (11.0 * t).sin(),
            ],
            external: [0.0; 3],
        };
        events += plant.advance_with_stats(1e-3, &u).expect("advance").events;
    }
    (plant.state().iter().map(|v| v.to_bits()).collect(), events)
}

/// The same run gives the same bits twice and in two threads at once, with events located on
/// the way. Mutant: a budget of events shared by all calls (a `static` counter, fallback after
/// 50 events in all) in place of the per-segment count makes the second run differ from the
/// first.
#[test]
fn event_integrator_is_deterministic_across_runs_and_threads() {
    let p = robot();
    let (a, events) = robot_run(&p);
    assert!(events > 20, "only {events} events");
    assert_eq!(a, robot_run(&p).0);
    let handles: Vec<_> = (0..2)
        .map(|_| std::thread::spawn(move || robot_run(&p).0))
        .collect();
    for h in handles {
        assert_eq!(h.join().expect("thread"), a);
    }
}

/// The setting is read from a plant file and checked: `method = "rk4-events"` with its
/// fields, and each out-of-range field refused by name.
#[test]
fn rk4_events_setting_parses_and_is_validated() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/nsa-joint.toml"),
    )
    .expect("model");
    let with = |s: &str| {
        text.replace(
            "method = \"rk4\"\nmax_substep = 2.5e-4 ",
            &format!("method = \"rk4-events\"\n{s}\n#"),
        )
    };
    let ok = with(
        "max_step = 1e-3\nmax_events = 8\nfallback_substeps = 4\nband = 1.0\nband_substeps = 2",
    );
    let p = PlantParams::from_toml_str(&ok, "x").expect("parse");
    assert_eq!(p.integrator(), Integrator::RK4_EVENTS);
    Plant::new(&p).expect("valid");
    for (bad, name) in [
        ("max_step = 1e-9\nmax_events = 8\nfallback_substeps = 4\nband = 1.0\nband_substeps = 2", "max_step"),
        ("max_step = 1e-3\nmax_events = 65\nfallback_substeps = 4\nband = 1.0\nband_substeps = 2", "max_events"),
        ("max_step = 1e-3\nmax_events = 8\nfallback_substeps = 0\nband = 1.0\nband_substeps = 2", "fallback_substeps"),
        ("max_step = 1e-3\nmax_events = 8\nfallback_substeps = 4\nband = -1.0\nband_substeps = 2", "band"),
        ("max_step = 1e-3\nmax_events = 8\nfallback_substeps = 4\nband = 1.0\nband_substeps = 0", "band_substeps"),
    ] {
        let p = PlantParams::from_toml_str(&with(bad), "x").expect("parse");
        let e = Plant::new(&p).expect_err(bad).to_string();
        assert!(e.contains(&format!("integrator.{name}")), "{e}");
    }
}
