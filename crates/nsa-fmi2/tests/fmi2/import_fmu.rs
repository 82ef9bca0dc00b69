//! The importer against a real FMU binary: the C fixture `csrc/test_fmu.c`, compiled with the
//! system C compiler and zipped in a temporary directory by each test.

use nsa_fmi2::import::{Fmu, ImportError, InstanceOptions, OpenOptions, StepStatus};
use nsa_fmi2_testing::fixture::{write_fmu, LinearFmu};
use std::path::{Path, PathBuf};

struct Env {
    work: tempfile::TempDir,
    unpack: tempfile::TempDir,
}

impl Env {
    fn new() -> Self {
        Self {
            work: tempfile::tempdir().expect("tempdir"),
            unpack: tempfile::tempdir().expect("tempdir"),
        }
    }
    fn build(&self, spec: &LinearFmu) -> PathBuf {
        spec.build_in(self.work.path())
    }
    fn opts(&self) -> OpenOptions {
        OpenOptions {
            unpack_in: Some(self.unpack.path().to_path_buf()),
            ..Default::default()
        }
    }
    fn open(&self, p: &Path) -> Result<Fmu, ImportError> {
        Fmu::open_with(p, &self.opts())
    }
    fn leftovers(&self) -> usize {
        std::fs::read_dir(self.unpack.path())
            .expect("read unpack dir")
            .count()
    }
}

fn run_integrator(fmu: &Fmu, name: &str, u: f64, h: f64, n: usize) -> f64 {
    let inst = fmu
        .instantiate(name, &InstanceOptions::default())
        .expect("instantiate");
    inst.setup_experiment(None, 0.0, None).expect("setup");
    inst.enter_initialization_mode().expect("enter");
    inst.set_real(&[0], &[u]).expect("set u");
    inst.exit_initialization_mode().expect("exit");
    for k in 0..n {
        let st = inst.do_step(k as f64 * h, h, true).expect("step");
        assert_eq!(st, StepStatus::Ok);
    }
    let mut y = [0.0];
    inst.get_real(&[1], &mut y).expect("get y");
    inst.terminate().expect("terminate");
    y[0]
}

#[test]
fn runs_an_fmu_and_exchanges_all_types() {
    let env = Env::new();
    let path = env.build(&LinearFmu::integrator("Integ"));
    let fmu = env.open(&path).expect("open");
    assert_eq!(fmu.description().model_name, "Integ");
    assert_eq!(env.leftovers(), 1, "one unpack directory while open");
    // dx/dt = u = 2 over 100 steps of 0.01: x = 2.
    let y = run_integrator(&fmu, "a", 2.0, 0.01, 100);
    assert!((y - 2.0).abs() < 1e-12, "y = {y}");

    let inst = fmu
        .instantiate("b", &InstanceOptions::default())
        .expect("instantiate");
    inst.setup_experiment(Some(1e-6), 0.0, Some(1.0))
        .expect("setup");
    inst.enter_initialization_mode().expect("enter");
    inst.exit_initialization_mode().expect("exit");
    inst.set_boolean(&[0], &[1]).expect("set flag");
    let mut b = [0];
    inst.get_boolean(&[0], &mut b).expect("get flag");
    assert_eq!(b, [1]);
    inst.set_string(&[0], &["hello %s world"])
        .expect("set label");
    assert_eq!(
        inst.get_string(&[0]).expect("get label"),
        ["hello %s world"]
    );
    inst.do_step(0.0, 0.5, true).expect("step");
    let mut steps = [0];
    inst.get_integer(&[0], &mut steps).expect("steps");
    assert_eq!(steps, [1]);
    // A bad value reference is an error naming the function, with the FMU's own message.
    let err = inst.get_real(&[99], &mut [0.0]).expect_err("unknown vr");
    let text = err.to_string();
    assert!(
        text.contains("fmi2GetReal") && text.contains("99"),
        "{text}"
    );
    // Mismatched lengths are caught before the FMU is called.
    assert!(inst.set_real(&[0, 2], &[1.0]).is_err());
    drop(inst);
    drop(fmu);
    assert_eq!(env.leftovers(), 0, "unpack directory removed");
}

#[test]
fn logger_formats_messages_per_instance() {
    let env = Env::new();
    let fmu = env
        .open(&env.build(&LinearFmu::integrator("Logs")))
        .expect("open");
    let opts = InstanceOptions {
        logging_on: true,
        ..Default::default()
    };
    let i1 = fmu.instantiate("first", &opts).expect("i1");
    let i2 = fmu.instantiate("second", &opts).expect("i2");
    let l1 = i1.log();
    assert_eq!(l1.len(), 1);
    assert_eq!(l1[0].instance, "first");
    assert_eq!(l1[0].message, "instantiated 'first' (GUID {Logs-0001})");
    assert_eq!(i2.log()[0].instance, "second");
    assert_eq!(i1.take_log().len(), 1);
    assert!(i1.log().is_empty());
}

#[test]
fn fmu_state_roundtrip_and_serialization() {
    let env = Env::new();
    let fmu = env
        .open(&env.build(&LinearFmu::integrator("State")))
        .expect("open");
    let inst = fmu
        .instantiate("s", &InstanceOptions::default())
        .expect("instantiate");
    inst.setup_experiment(None, 0.0, None).expect("setup");
    inst.enter_initialization_mode().expect("enter");
    inst.set_real(&[0], &[1.0]).expect("u");
    inst.exit_initialization_mode().expect("exit");
    inst.do_step(0.0, 0.25, true).expect("step");
    let saved = inst.get_state().expect("get state");
    let bytes = inst.serialize_state(&saved).expect("serialize");
    inst.do_step(0.25, 0.25, false).expect("step");
    let mut y = [0.0];
    inst.get_real(&[1], &mut y).expect("y");
    assert!((y[0] - 0.5).abs() < 1e-15);
    inst.set_state(&saved).expect("rollback");
    inst.get_real(&[1], &mut y).expect("y");
    assert!(
        (y[0] - 0.25).abs() < 1e-15,
        "rolled back to 0.25, got {}",
        y[0]
    );
    inst.do_step(0.25, 0.5, false).expect("step");
    inst.get_real(&[1], &mut y).expect("y");
    assert!((y[0] - 0.75).abs() < 1e-15);
    let restored = inst.deserialize_state(&bytes).expect("deserialize");
    inst.set_state(&restored).expect("set deserialized");
    inst.get_real(&[1], &mut y).expect("y");
    assert!((y[0] - 0.25).abs() < 1e-15);
    assert!(inst.deserialize_state(&bytes[..3]).is_err());
    drop(saved);
    drop(restored);

    let no_state = LinearFmu {
        can_get_and_set_state: false,
        ..LinearFmu::integrator("NoState")
    };
    let fmu2 = env.open(&env.build(&no_state)).expect("open");
    let i2 = fmu2
        .instantiate("n", &InstanceOptions::default())
        .expect("instantiate");
    let err = i2.get_state().expect_err("undeclared capability");
    assert!(err.to_string().contains("canGetAndSetFMUstate"));
}

#[test]
fn discard_is_reported_with_last_successful_time() {
    let env = Env::new();
    let fmu = env
        .open(&env.build(&LinearFmu::integrator("Disc")))
        .expect("open");
    let inst = fmu
        .instantiate("d", &InstanceOptions::default())
        .expect("instantiate");
    inst.setup_experiment(None, 0.0, None).expect("setup");
    inst.enter_initialization_mode().expect("enter");
    inst.set_real(&[7], &[0.3]).expect("discard_after");
    inst.exit_initialization_mode().expect("exit");
    assert_eq!(inst.do_step(0.0, 0.25, true).expect("step"), StepStatus::Ok);
    assert_eq!(
        inst.do_step(0.25, 0.25, true).expect("step"),
        StepStatus::Discard
    );
    assert!((inst.last_successful_time().expect("status") - 0.3).abs() < 1e-15);
    // A drifting communication point is an fmi2Error, reported with the FMU's message.
    let err = inst.do_step(0.31, 0.1, true).expect_err("drift");
    match err {
        ImportError::Call {
            function,
            status,
            log,
            ..
        } => {
            assert_eq!(function, "fmi2DoStep");
            assert_eq!(status, nsa_fmi2::types::fmi2Status::fmi2Error);
            assert!(log
                .iter()
                .any(|r| r.message.contains("currentCommunicationPoint")));
        }
        e => panic!("wrong error {e}"),
    }
}

#[test]
fn instances_move_to_other_threads() {
    let env = Env::new();
    let fmu = env
        .open(&env.build(&LinearFmu::integrator("Threads")))
        .expect("open");
    let handles: Vec<_> = (0..2)
        .map(|i| {
            let inst = fmu
                .instantiate(&format!("t{i}"), &InstanceOptions::default())
                .expect("instantiate");
            std::thread::spawn(move || {
                inst.setup_experiment(None, 0.0, None).expect("setup");
                inst.enter_initialization_mode().expect("enter");
                inst.set_real(&[0], &[i as f64 + 1.0]).expect("u");
                inst.exit_initialization_mode().expect("exit");
                for k in 0..10 {
                    inst.do_step(k as f64 * 0.1, 0.1, true).expect("step");
                }
                let mut y = [0.0];
                inst.get_real(&[1], &mut y).expect("y");
                y[0]
            })
        })
        .collect();
    let ys: Vec<f64> = handles
        .into_iter()
        .map(|h| h.join().expect("join"))
        .collect();
    assert!(
        (ys[0] - 1.0).abs() < 1e-12 && (ys[1] - 2.0).abs() < 1e-12,
        "{ys:?}"
    );
    // The library outlives the Fmu handle while an instance lives.
    let inst = fmu
        .instantiate("late", &InstanceOptions::default())
        .expect("instantiate");
    drop(fmu);
    inst.setup_experiment(None, 0.0, None)
        .expect("setup after the Fmu is dropped");
    assert_eq!(env.leftovers(), 1);
    drop(inst);
    assert_eq!(env.leftovers(), 0);
}

fn fixture_parts(env: &Env, spec: &LinearFmu) -> (String, Vec<u8>) {
    let so = env
        .work
        .path()
        .join(format!("{}.so", spec.model_identifier));
    nsa_fmi2_testing::fixture::compile(env.work.path(), &spec.guid, spec.omit_cancel_step, &so)
        .expect("compile");
    (
        spec.model_description(),
        std::fs::read(so).expect("read so"),
    )
}

#[test]
fn bad_fmus_are_typed_errors_and_leave_nothing_behind() {
    let env = Env::new();
    let spec = LinearFmu::integrator("Bad");
    let (xml, so) = fixture_parts(&env, &spec);
    let w = env.work.path();
    let bin = "binaries/linux64/Bad.so";

    let missing = w.join("nope.fmu");
    assert!(matches!(env.open(&missing), Err(ImportError::Io { .. })));

    let not_zip = w.join("notzip.fmu");
    std::fs::write(&not_zip, b"this is not a zip").expect("write");
    assert!(matches!(
        env.open(&not_zip),
        Err(ImportError::NotZip { .. })
    ));

    let no_md = w.join("nomd.fmu");
    write_fmu(&no_md, &[(bin, so.clone())]).expect("zip");
    assert!(matches!(
        env.open(&no_md),
        Err(ImportError::MissingModelDescription { .. })
    ));

    let malformed = w.join("malformed.fmu");
    let broken = xml.replace("</ModelVariables>", "");
    write_fmu(
        &malformed,
        &[
            ("modelDescription.xml", broken.into_bytes()),
            (bin, so.clone()),
        ],
    )
    .expect("zip");
    let err = env.open(&malformed).expect_err("malformed");
    assert!(matches!(err, ImportError::Xml { .. }), "{err}");
    assert!(err.to_string().contains("line"), "{err}");

    let no_bin = w.join("nobin.fmu");
    write_fmu(
        &no_bin,
        &[("modelDescription.xml", xml.clone().into_bytes())],
    )
    .expect("zip");
    match env.open(&no_bin) {
        Err(ImportError::MissingBinary { binary, .. }) => assert_eq!(binary, bin),
        other => panic!("expected MissingBinary, got {other:?}"),
    }

    let spec_ms = LinearFmu {
        omit_cancel_step: true,
        ..LinearFmu::integrator("Bad")
    };
    let (_, so_ms) = fixture_parts(&env, &spec_ms);
    let no_sym = w.join("nosym.fmu");
    write_fmu(
        &no_sym,
        &[
            ("modelDescription.xml", xml.clone().into_bytes()),
            (bin, so_ms),
        ],
    )
    .expect("zip");
    match env.open(&no_sym) {
        Err(e @ ImportError::MissingSymbol { .. }) => {
            let t = e.to_string();
            assert!(t.contains("fmi2CancelStep") && t.contains("Bad.so"), "{t}");
        }
        other => panic!("expected MissingSymbol, got {other:?}"),
    }

    let guid = w.join("guid.fmu");
    let other_guid = xml.replace("{Bad-0001}", "{someone-else}");
    write_fmu(
        &guid,
        &[("modelDescription.xml", other_guid.into_bytes()), (bin, so)],
    )
    .expect("zip");
    let fmu = env
        .open(&guid)
        .expect("opens: the GUID is checked by the FMU");
    match fmu.instantiate("g", &InstanceOptions::default()) {
        Err(e @ ImportError::Instantiate { .. }) => {
            let t = e.to_string();
            assert!(t.contains("wrong GUID {someone-else}"), "{t}");
        }
        other => panic!("expected Instantiate error, got {other:?}"),
    }
    drop(fmu);

    assert_eq!(env.leftovers(), 0, "no unpack directory left behind");
}

#[test]
fn raw_library_resolves_the_whole_table_or_names_the_missing_symbol() {
    use nsa_fmi2::import::RawLibrary;
    let env = Env::new();
    let w = env.work.path();
    let full = w.join("full.so");
    nsa_fmi2_testing::fixture::compile(w, "{Raw-0001}", false, &full).expect("compile");
    let raw = RawLibrary::load(&full).expect("load a complete binary");
    // The table calls into the binary.
    let v = unsafe { std::ffi::CStr::from_ptr((raw.fmi2GetVersion)()) };
    assert_eq!(v.to_str().expect("utf-8"), "2.0");
    // Other symbols: present ones resolve, absent ones are typed errors naming the symbol.
    let get_version: unsafe extern "C" fn() -> *const std::ffi::c_char =
        unsafe { raw.symbol("fmi2GetVersion") }.expect("fmi2GetVersion by name");
    assert_eq!(
        get_version as usize,
        raw.functions().fmi2GetVersion as usize
    );
    match unsafe { raw.symbol::<unsafe extern "C" fn()>("no_such_symbol") } {
        Err(ImportError::MissingSymbol { symbol, binary, .. }) => {
            assert_eq!(
                (symbol.as_str(), binary.as_str()),
                ("no_such_symbol", "full.so")
            );
        }
        Err(e) => panic!("expected MissingSymbol, got {e}"),
        Ok(_) => panic!("expected MissingSymbol, got a symbol"),
    }

    let partial = w.join("partial.so");
    nsa_fmi2_testing::fixture::compile(w, "{Raw-0001}", true, &partial).expect("compile");
    match RawLibrary::load(&partial) {
        Err(ImportError::MissingSymbol { symbol, .. }) => assert_eq!(symbol, "fmi2CancelStep"),
        Err(e) => panic!("expected MissingSymbol, got {e}"),
        Ok(_) => panic!("a binary without fmi2CancelStep must not load"),
    }
    match RawLibrary::load(&w.join("absent.so")) {
        Err(ImportError::LoadLibrary { binary, .. }) => assert_eq!(binary, "absent.so"),
        Err(e) => panic!("expected LoadLibrary, got {e}"),
        Ok(_) => panic!("an absent file must not load"),
    }
}

/// Sets the declared uncompressed size of every zip entry named `name` (local header and
/// central directory) to `size`: a zip that lies about its contents.
fn lie_about_size(fmu: &Path, name: &str, size: u32) {
    let mut b = std::fs::read(fmu).expect("read fmu");
    let n = name.as_bytes();
    let mut patched = 0;
    for i in 0..b.len().saturating_sub(46) {
        let (sig, name_at, size_at) = match &b[i..i + 4] {
            [0x50, 0x4b, 0x03, 0x04] => ("local", i + 30, i + 22),
            [0x50, 0x4b, 0x01, 0x02] => ("central", i + 46, i + 24),
            _ => continue,
        };
        let len_at = if sig == "local" { i + 26 } else { i + 28 };
        let len = u16::from_le_bytes([b[len_at], b[len_at + 1]]) as usize;
        if len == n.len() && b.get(name_at..name_at + len) == Some(n) {
            b[size_at..size_at + 4].copy_from_slice(&size.to_le_bytes());
            patched += 1;
        }
    }
    assert_eq!(patched, 2, "local and central header of {name}");
    std::fs::write(fmu, b).expect("write fmu");
}

#[test]
fn size_limits_refuse_large_entries_naming_file_entry_and_limit() {
    use nsa_fmi2::import::Limits;
    let env = Env::new();
    let spec = LinearFmu::integrator("Big");
    let (xml, so) = fixture_parts(&env, &spec);
    let w = env.work.path();
    let bin = "binaries/linux64/Big.so";

    // A small archive whose description inflates past the default 64 MiB (trailing
    // whitespace after the root element is well-formed XML).
    let limit = nsa_fmi2::import::DEFAULT_MAX_DESCRIPTION_BYTES;
    let mut padded = xml.clone().into_bytes();
    padded.resize(limit as usize + 1, b' ');
    let bomb = w.join("bomb.fmu");
    write_fmu(
        &bomb,
        &[("modelDescription.xml", padded), (bin, so.clone())],
    )
    .expect("zip");
    assert!(std::fs::metadata(&bomb).expect("meta").len() < (1 << 20));
    let err = env.open(&bomb).expect_err("description above the limit");
    let t = err.to_string();
    assert!(matches!(err, ImportError::TooLarge { .. }), "{t}");
    for part in [
        bomb.display().to_string(),
        "modelDescription.xml".into(),
        limit.to_string(),
        "NSA_MAX_DESCRIPTION_BYTES".into(),
    ] {
        assert!(t.contains(&part), "{part} missing in: {t}");
    }
    // The master's check reads it the same way.
    let err = nsa_fmi2::import::read_model_description(&bomb).expect_err("refused");
    assert!(matches!(err, ImportError::TooLarge { .. }), "{err}");

    // A header that lies: it declares 100 bytes, the stream inflates past the limit.
    let small = Limits {
        description_bytes: 4096,
        ..Limits::default()
    };
    let mut long = xml.clone().into_bytes();
    long.resize(10_000, b' ');
    let liar = w.join("liar.fmu");
    write_fmu(&liar, &[("modelDescription.xml", long), (bin, so.clone())]).expect("zip");
    lie_about_size(&liar, "modelDescription.xml", 100);
    let opts = OpenOptions {
        limits: Some(small),
        ..env.opts()
    };
    // (The zip reader already stops at the declared size; the bounded read stops at the
    // limit in any case.) Refused before parsing, naming the file and the entry.
    let err = Fmu::open_with(&liar, &opts).expect_err("lying header");
    let t = err.to_string();
    assert!(
        !matches!(err, ImportError::Xml { .. })
            && t.contains(&liar.display().to_string())
            && t.contains("modelDescription.xml")
            && t.contains("declared"),
        "{t}"
    );

    // A resource above the unpacked limit is refused, naming it.
    let res = w.join("res.fmu");
    write_fmu(
        &res,
        &[
            ("modelDescription.xml", xml.clone().into_bytes()),
            (bin, so.clone()),
            ("resources/big.bin", vec![0u8; 3 << 20]),
        ],
    )
    .expect("zip");
    let opts = OpenOptions {
        limits: Some(Limits {
            unpacked_bytes: 2 << 20,
            ..Limits::default()
        }),
        ..env.opts()
    };
    let err = Fmu::open_with(&res, &opts).expect_err("resource above the limit");
    let t = err.to_string();
    assert!(matches!(err, ImportError::TooLarge { .. }), "{t}");
    for part in ["resources/big.bin", "2097152", "NSA_MAX_UNPACKED_BYTES"] {
        assert!(t.contains(part), "{part} missing in: {t}");
    }

    // Within the limits it opens, unpacking only this platform's binary and resources/.
    let extra = w.join("extra.fmu");
    write_fmu(
        &extra,
        &[
            ("modelDescription.xml", xml.into_bytes()),
            (bin, so),
            ("resources/table.txt", b"1 2 3".to_vec()),
            ("binaries/win64/Big.dll", vec![0u8; 1 << 20]),
            ("sources/big.c", vec![b' '; 1 << 20]),
            ("documentation/index.html", b"<html/>".to_vec()),
        ],
    )
    .expect("zip");
    let fmu = env.open(&extra).expect("opens");
    let dir = fmu.library().unpacked_dir();
    assert!(dir.join("resources/table.txt").is_file());
    assert!(dir.join(bin).is_file());
    for skipped in [
        "binaries/win64",
        "sources",
        "documentation",
        "modelDescription.xml",
    ] {
        assert!(!dir.join(skipped).exists(), "{skipped} was unpacked");
    }
    drop(fmu);
    assert_eq!(env.leftovers(), 0, "no unpack directory left behind");
}

#[test]
fn size_limits_parse_from_the_environment_syntax() {
    use nsa_fmi2::import::parse_size;
    assert_eq!(parse_size("67108864"), Some(64 << 20));
    assert_eq!(parse_size("64M"), Some(64 << 20));
    assert_eq!(parse_size("2G"), Some(2 << 30));
    assert_eq!(parse_size("8k"), Some(8 << 10));
    for bad in ["", "M", "-1", "1.5G", "12x", "99999999999999999999G"] {
        assert_eq!(parse_size(bad), None, "{bad}");
    }
}

#[test]
fn open_described_does_not_parse_again_and_refuses_a_rewritten_archive() {
    let env = Env::new();
    let spec = LinearFmu::integrator("Once");
    let (xml, so) = fixture_parts(&env, &spec);
    let p = env.work.path().join("once.fmu");
    let bin = "binaries/linux64/Once.so";
    write_fmu(
        &p,
        &[
            ("modelDescription.xml", xml.clone().into_bytes()),
            (bin, so.clone()),
        ],
    )
    .expect("zip");
    let described = nsa_fmi2::import::read_described(&p).expect("read");
    let before = nsa_fmi2::xml_read::parses_on_this_thread();
    let fmu = Fmu::open_described(&described, &env.opts()).expect("open");
    assert_eq!(
        nsa_fmi2::xml_read::parses_on_this_thread(),
        before,
        "no second parse"
    );
    assert_eq!(fmu.description().guid, "{Once-0001}");
    drop(fmu);
    // The archive is rewritten with another description after it was read.
    let other = xml.replace("{Once-0001}", "{Once-0002}");
    write_fmu(
        &p,
        &[("modelDescription.xml", other.into_bytes()), (bin, so)],
    )
    .expect("zip");
    match Fmu::open_described(&described, &env.opts()) {
        Err(e @ ImportError::Changed { .. }) => {
            assert!(e.to_string().contains("once.fmu"), "{e}")
        }
        other => panic!("expected Changed, got {other:?}"),
    }
    assert_eq!(env.leftovers(), 0);
}
