//! Instances are independent: two instances with different parameters stepped in two threads
//! give exactly the results of the same two runs one after the other.

use crate::export_support::*;
use nsa_fmi2::types::status::*;

fn trajectory(name: &str, k: f64, n: usize) -> Vec<u64> {
    let i = Inst::new(name);
    assert_eq!(i.set_real(&[vr("k")], &[k]), fmi2OK);
    assert_eq!(i.setup(0.0), fmi2OK);
    assert_eq!(i.enter(), fmi2OK);
    assert_eq!(i.exit(), fmi2OK);
    let h = 1e-3;
    let mut out = Vec::with_capacity(n);
    for s in 0..n {
        let t = s as f64 * h;
        assert_eq!(i.set_real(&[vr("F")], &[t.cos()]), fmi2OK);
        assert_eq!(i.step(t, h), fmi2OK);
        out.push(i.get_real(&[vr("x")]).unwrap()[0].to_bits());
    }
    out
}

#[test]
fn two_instances_in_two_threads_match_sequential_runs() {
    let n = 5000;
    api(); // load once before the threads start
    let seq_a = trajectory("seq-a", 4.0, n);
    let seq_b = trajectory("seq-b", 25.0, n);
    assert_ne!(
        seq_a, seq_b,
        "different parameters must give different runs"
    );
    let ta = std::thread::spawn(move || trajectory("par-a", 4.0, n));
    let tb = std::thread::spawn(move || trajectory("par-b", 25.0, n));
    assert_eq!(ta.join().unwrap(), seq_a);
    assert_eq!(tb.join().unwrap(), seq_b);
}

#[test]
fn interleaved_instances_do_not_share_state() {
    let a = Inst::initialized("a");
    let b = Inst::initialized("b");
    assert_eq!(a.set_real(&[vr("F")], &[5.0]), fmi2OK);
    for k in 0..10 {
        assert_eq!(a.step(k as f64 * 0.1, 0.1), fmi2OK);
        assert_eq!(b.step(k as f64 * 0.1, 0.1), fmi2OK);
    }
    let fresh = Inst::initialized("c");
    for k in 0..10 {
        assert_eq!(fresh.step(k as f64 * 0.1, 0.1), fmi2OK);
    }
    assert_eq!(b.get_real(&[vr("x")]), fresh.get_real(&[vr("x")]));
    assert_ne!(a.get_real(&[vr("x")]), b.get_real(&[vr("x")]));
}
