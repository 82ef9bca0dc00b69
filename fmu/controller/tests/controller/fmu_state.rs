//! FMU states of the real FMUs: a coupled pair saved mid-run and restored (in place, and
//! serialized into fresh instances) continues bitwise identically; two pairs in two threads
//! give the results of the same two runs one after the other.

use crate::fmu_support::*;
use nsa_fmi2::types::status::*;

fn run(c: &Inst, p: &Inst, n: usize, t0: f64, ts: f64, k0: usize, steps: usize) -> Vec<Vec<u64>> {
    (k0..k0 + steps)
        .map(|k| master_step(c, p, n, t0 + k as f64 * ts, ts))
        .collect()
}

#[test]
fn coupled_pair_state_round_trips_are_bitwise_exact() {
    for (file, label) in [
        ("single-joint-sine", "tsm"),
        ("robot-circle", "pd-cascade"),
        ("robot-circle", "pd-paper"),
    ] {
        let exp = experiment(file);
        let (n, t0, ts) = (exp.n_joints(), exp.file.t0, exp.file.ts);
        let (c, p) = pair(&exp, label, "a");
        run(&c, &p, n, t0, ts, 0, 300);
        let (sc, sp) = (get_state(&c), get_state(&p));
        let first = run(&c, &p, n, t0, ts, 300, 200);
        // In place.
        c.ok(unsafe { (c.lib.api.fmi2SetFMUstate)(c.c, sc) }, "set c");
        p.ok(unsafe { (p.lib.api.fmi2SetFMUstate)(p.c, sp) }, "set p");
        assert_eq!(run(&c, &p, n, t0, ts, 300, 200), first, "{file}: in place");
        // Serialized into fresh, merely instantiated instances.
        let (bc, bp) = (serialize(&c, sc), serialize(&p, sp));
        let c2 = Inst::new(controller(), "c2");
        let p2 = Inst::new(plant(), "p2");
        let sc2 = deserialize(&c2, &bc).unwrap();
        let sp2 = deserialize(&p2, &bp).unwrap();
        c2.ok(unsafe { (c2.lib.api.fmi2SetFMUstate)(c2.c, sc2) }, "set c2");
        p2.ok(unsafe { (p2.lib.api.fmi2SetFMUstate)(p2.c, sp2) }, "set p2");
        assert_eq!(
            run(&c2, &p2, n, t0, ts, 300, 200),
            first,
            "{file}: serialized"
        );
        // The bytes of one FMU are refused by the other.
        assert_eq!(deserialize(&c2, &bp), Err(fmi2Error));
        c2.log.expect("belongs to the model with GUID");
    }
}

#[test]
fn two_coupled_pairs_in_two_threads_match_sequential_runs() {
    let job = |label: &'static str, tag: &'static str| {
        move || {
            let exp = experiment("single-joint-sine");
            let (n, t0, ts) = (exp.n_joints(), exp.file.t0, exp.file.ts);
            let (c, p) = pair(&exp, label, tag);
            run(&c, &p, n, t0, ts, 0, 1500)
        }
    };
    controller();
    plant();
    let seq_tsm = job("tsm", "s1")();
    let seq_pd = job("pd-cascade", "s2")();
    assert_ne!(seq_tsm, seq_pd);
    let a = std::thread::spawn(job("tsm", "t1"));
    let b = std::thread::spawn(job("pd-cascade", "t2"));
    assert_eq!(a.join().unwrap(), seq_tsm);
    assert_eq!(b.join().unwrap(), seq_pd);
}
