//! The FMI 3.0 importer's typed access on a third-party binary: the Modelica Reference FMU
//! `Feedthrough` (built by `scripts/build-reference-fmus.sh CHECKOUT` into
//! target/reference-fmus, or `$NSA_REFERENCE_FMUS`), whose every output is its input of the
//! same type. Each value written through an input's setter comes back through the output's
//! getter: Float32, each integer type at the ends of its range (a UInt64 read through the Int64
//! getter would come back negative), Enumeration as Int64, String and Binary. Without the
//! built FMU the test says so and passes (CI has no checkout of the Reference FMUs).
//!
//! `Resource` reads `y.txt` from the resource path it is instantiated with, which FMI 3.0
//! wants as a file-system path ending in `/` (it appends the file name): its output `y` is the
//! file's first byte only if the importer passes it so.

use nsa_fmi2::description::BaseType;
use nsa_fmi2::import::{Fmu, InstanceOptions, OpenOptions};
use std::path::PathBuf;

fn reference3(model: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("NSA_REFERENCE_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| nsa_fmi2_testing::workspace_root().join("target/reference-fmus"));
    let p = dir.join(format!("fmi3/{model}.fmu"));
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "skipped: {} is not built (bash scripts/build-reference-fmus.sh CHECKOUT)",
            p.display()
        );
        None
    }
}

#[test]
fn every_fmi3_type_of_the_reference_feedthrough_round_trips() {
    let Some(path) = reference3("Feedthrough") else {
        return;
    };
    let tmp = tempfile::tempdir().expect("tempdir");
    let opts = OpenOptions {
        unpack_in: Some(tmp.path().to_path_buf()),
        ..Default::default()
    };
    let fmu = Fmu::open_with(&path, &opts).expect("open");
    let md = fmu.description().clone();
    let vr = |n: &str| {
        md.variable(n)
            .unwrap_or_else(|| panic!("{n}"))
            .value_reference
    };
    let inst = fmu
        .instantiate("f", &InstanceOptions::default())
        .expect("instantiate");
    inst.setup_experiment(None, 0.0, Some(1.0)).expect("setup");
    inst.enter_initialization_mode().expect("init");
    let ints: [(&str, BaseType, i128); 9] = [
        ("Int8", BaseType::Int8, i8::MIN as i128),
        ("UInt8", BaseType::UInt8, u8::MAX as i128),
        ("Int16", BaseType::Int16, i16::MIN as i128),
        ("UInt16", BaseType::UInt16, u16::MAX as i128),
        ("Int32", BaseType::Integer, i32::MIN as i128),
        ("UInt32", BaseType::UInt32, u32::MAX as i128),
        ("Int64", BaseType::Int64, i64::MIN as i128),
        ("UInt64", BaseType::UInt64, u64::MAX as i128),
        ("Enumeration", BaseType::Int64, 2),
    ];
    for (name, ty, v) in ints {
        let (i, o) = (vr(&format!("{name}_input")), vr(&format!("{name}_output")));
        inst.set_int(ty, &[i], &[v])
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut out = [0i128];
        inst.get_int(ty, &[o], &mut out)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(out[0], v, "{name}");
        // One past the end of the range is refused before the FMU is called.
        let (lo, hi) = ty.int_range().expect("an integer type");
        let past = if v == lo { v - 1 } else { hi + 1 };
        let e = inst.set_int(ty, &[i], &[past]).expect_err("out of range");
        assert!(e.to_string().contains("outside the range"), "{name}: {e}");
    }
    inst.set_float32(&[vr("Float32_continuous_input")], &[0.1f32])
        .expect("set Float32");
    let mut f = [0f32];
    inst.get_float32(&[vr("Float32_continuous_output")], &mut f)
        .expect("get Float32");
    assert_eq!(f[0].to_bits(), 0.1f32.to_bits());
    inst.set_string(&[vr("String_input")], &["nsa-cosim ✓"])
        .expect("set String");
    assert_eq!(
        inst.get_string(&[vr("String_output")]).expect("get String"),
        vec!["nsa-cosim ✓".to_string()]
    );
    let bytes: &[u8] = &[0, 1, 0xfe, 0xff, 0];
    inst.set_binary(&[vr("Binary_input")], &[bytes])
        .expect("set Binary");
    assert_eq!(
        inst.get_binary(&[vr("Binary_output")]).expect("get Binary"),
        vec![bytes.to_vec()]
    );
    inst.exit_initialization_mode().expect("exit init");
}

#[test]
fn the_reference_resource_fmu_reads_its_file_through_the_fmi3_resource_path() {
    let Some(path) = reference3("Resource") else {
        return;
    };
    let tmp = tempfile::tempdir().expect("tempdir");
    let opts = OpenOptions {
        unpack_in: Some(tmp.path().to_path_buf()),
        ..Default::default()
    };
    let fmu = Fmu::open_with(&path, &opts).expect("open");
    let location = fmu.resource_location();
    assert!(
        location.ends_with("/resources/") && location.starts_with('/'),
        "{location}"
    );
    let y = fmu.description().variable("y").expect("y").value_reference;
    let inst = fmu
        .instantiate("r", &InstanceOptions::default())
        .expect("instantiate");
    inst.setup_experiment(None, 0.0, Some(1.0)).expect("setup");
    inst.enter_initialization_mode().expect("init");
    inst.exit_initialization_mode().expect("exit init");
    let mut out = [0i32];
    inst.get_integer(&[y], &mut out)
        .unwrap_or_else(|e| panic!("the FMU could not read resources/y.txt: {e}"));
    assert_eq!(
        out[0], b'a' as i32,
        "y is the first byte of resources/y.txt"
    );
}
