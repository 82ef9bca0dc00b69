//! FMU states of the fixture: get/set and serialize/deserialize give bitwise identical
//! continuations; bytes that are not ours are refused with a reason.

use std::ptr::null_mut;

use crate::export_support::*;
use nsa_fmi2::types::status::*;
use nsa_fmi2::types::*;

const H: f64 = 0.01;

/// Steps `n` times from `t0` with a force that changes every step; returns (x, v, a) bits.
fn run(i: &Inst, t0: f64, n: usize) -> Vec<[u64; 3]> {
    let vrs = [vr("x"), vr("v"), vr("a")];
    let mut out = Vec::new();
    for k in 0..n {
        let t = t0 + k as f64 * H;
        assert_eq!(i.set_real(&[vr("F")], &[(3.0 * t).sin()]), fmi2OK);
        assert_eq!(i.step(t, H), fmi2OK);
        let y = i.get_real(&vrs).unwrap();
        out.push([y[0].to_bits(), y[1].to_bits(), y[2].to_bits()]);
    }
    out
}

fn serialize(i: &Inst, s: fmi2FMUstate) -> Vec<u8> {
    let a = api();
    let mut size = 0usize;
    assert_eq!(
        unsafe { (a.fmi2SerializedFMUstateSize)(i.c, s, &mut size) },
        fmi2OK
    );
    let mut bytes = vec![0u8; size];
    assert_eq!(
        unsafe { (a.fmi2SerializeFMUstate)(i.c, s, bytes.as_mut_ptr() as *mut fmi2Byte, size) },
        fmi2OK
    );
    bytes
}

fn deserialize(i: &Inst, bytes: &[u8]) -> Result<fmi2FMUstate, fmi2Status> {
    let mut s: fmi2FMUstate = null_mut();
    let st = unsafe {
        (api().fmi2DeSerializeFMUstate)(i.c, bytes.as_ptr() as *const fmi2Byte, bytes.len(), &mut s)
    };
    if st == fmi2OK {
        Ok(s)
    } else {
        Err(st)
    }
}

#[test]
fn get_set_state_then_stepping_again_is_bitwise_identical() {
    let i = Inst::initialized("gs");
    run(&i, 0.0, 37);
    let a = api();
    let mut s: fmi2FMUstate = null_mut();
    assert_eq!(unsafe { (a.fmi2GetFMUstate)(i.c, &mut s) }, fmi2OK);
    assert!(!s.is_null());
    let first = run(&i, 0.37, 50);
    assert_eq!(unsafe { (a.fmi2SetFMUstate)(i.c, s) }, fmi2OK);
    let again = run(&i, 0.37, 50);
    assert_eq!(first, again);
    // Overwriting an existing state in place keeps the pointer.
    let before = s;
    assert_eq!(unsafe { (a.fmi2GetFMUstate)(i.c, &mut s) }, fmi2OK);
    assert_eq!(s, before);
    assert_eq!(unsafe { (a.fmi2FreeFMUstate)(i.c, &mut s) }, fmi2OK);
    assert!(s.is_null());
    // Freeing a stale copy is refused, as is setting it.
    let mut stale = before;
    assert_eq!(unsafe { (a.fmi2FreeFMUstate)(i.c, &mut stale) }, fmi2Error);
    i.log.expect("is not a state of this instance");
    assert_eq!(unsafe { (a.fmi2SetFMUstate)(i.c, before) }, fmi2Error);
    i.log.expect("is not an FMU state of this instance");
    assert_eq!(unsafe { (a.fmi2SetFMUstate)(i.c, null_mut()) }, fmi2Error);
    i.log.expect("FMUstate is NULL");
}

#[test]
fn serialized_state_restores_bitwise_in_the_same_and_in_another_instance() {
    let i = Inst::initialized("ser");
    // A tunable parameter changed after initialization must travel with the state.
    assert_eq!(i.set_real(&[vr("c")], &[0.7]), fmi2OK);
    run(&i, 0.0, 20);
    let a = api();
    let mut s: fmi2FMUstate = null_mut();
    assert_eq!(unsafe { (a.fmi2GetFMUstate)(i.c, &mut s) }, fmi2OK);
    let bytes = serialize(&i, s);
    assert_eq!(&bytes[..8], b"NSAFMI2S");
    let first = run(&i, 0.2, 40);

    let s2 = deserialize(&i, &bytes).unwrap();
    assert_eq!(unsafe { (a.fmi2SetFMUstate)(i.c, s2) }, fmi2OK);
    assert_eq!(run(&i, 0.2, 40), first);

    let j = Inst::initialized("other");
    let s3 = deserialize(&j, &bytes).unwrap();
    assert_eq!(unsafe { (a.fmi2SetFMUstate)(j.c, s3) }, fmi2OK);
    assert_eq!(j.get_real(&[vr("c")]).unwrap(), vec![0.7]);
    assert_eq!(run(&j, 0.2, 40), first);
    // Serializing the restored state gives the same bytes.
    assert_eq!(serialize(&j, s3), bytes);
    // A state of instance i is not a state of j.
    assert_eq!(unsafe { (a.fmi2SetFMUstate)(j.c, s) }, fmi2Error);
    j.log.expect("not an FMU state of this instance");
    // States left allocated are freed with their instances (drop of i and j).
}

#[test]
fn foreign_or_damaged_bytes_are_refused_with_a_reason() {
    let i = Inst::initialized("bad");
    let a = api();
    let mut s: fmi2FMUstate = null_mut();
    assert_eq!(unsafe { (a.fmi2GetFMUstate)(i.c, &mut s) }, fmi2OK);
    let good = serialize(&i, s);

    assert_eq!(deserialize(&i, b"hello"), Err(fmi2Error));
    i.log.expect("too short");
    let mut junk = good.clone();
    junk[..8].copy_from_slice(b"PNGIMAGE");
    assert_eq!(deserialize(&i, &junk), Err(fmi2Error));
    i.log.expect("not an FMU state of nsa-fmi2");
    let mut flipped = good.clone();
    let n = flipped.len();
    flipped[n - 20] ^= 0x01;
    assert_eq!(deserialize(&i, &flipped), Err(fmi2Error));
    i.log.expect("checksum mismatch");
    let mut version = good.clone();
    version[8] = 99;
    assert_eq!(deserialize(&i, &version), Err(fmi2Error));
    i.log.expect("format version 99");
    let truncated = &good[..good.len() - 30];
    assert_eq!(deserialize(&i, truncated), Err(fmi2Error));
    let mut other_guid = good.clone();
    other_guid[17] = if other_guid[17] == b'0' { b'1' } else { b'0' };
    assert_eq!(deserialize(&i, &other_guid), Err(fmi2Error));
    i.log.expect("belongs to the model with GUID");

    // Buffer too small, NULL buffer.
    let mut small = vec![0u8; good.len() - 1];
    let st = unsafe {
        (a.fmi2SerializeFMUstate)(i.c, s, small.as_mut_ptr() as *mut fmi2Byte, small.len())
    };
    assert_eq!(st, fmi2Error);
    i.log.expect("is smaller than the serialized state");
    let st = unsafe { (a.fmi2SerializeFMUstate)(i.c, s, null_mut(), 10) };
    assert_eq!(st, fmi2Error);
    let mut size = 0usize;
    let st = unsafe { (a.fmi2SerializedFMUstateSize)(i.c, null_mut(), &mut size) };
    assert_eq!(st, fmi2Error);
    i.log.expect("is not an FMU state of this instance");
    // The good bytes still work after all that.
    assert!(deserialize(&i, &good).is_ok());
}

#[test]
fn a_state_taken_before_initialization_brings_the_instance_back_there() {
    let i = Inst::new("early");
    assert_eq!(i.setup(0.0), fmi2OK);
    let a = api();
    let mut s: fmi2FMUstate = null_mut();
    assert_eq!(unsafe { (a.fmi2GetFMUstate)(i.c, &mut s) }, fmi2OK);
    assert_eq!(i.enter(), fmi2OK);
    assert_eq!(i.exit(), fmi2OK);
    let first = run(&i, 0.0, 10);
    assert_eq!(unsafe { (a.fmi2SetFMUstate)(i.c, s) }, fmi2OK);
    assert_eq!(i.step(0.0, H), fmi2Error);
    i.log.expect("not allowed in state instantiated");
    assert_eq!(i.enter(), fmi2OK);
    assert_eq!(i.exit(), fmi2OK);
    assert_eq!(run(&i, 0.0, 10), first);
}
