//! Both FMUs packaged as .fmu archives (`nsa_fmi2::export::package`, what `nsa-cosim fmu`
//! does) and driven through the workspace's real importer (`nsa_fmi2::import`): the packaged
//! FMUs load, their description parses, and the coupled loop gives bitwise the same result as
//! driving the built libraries directly.

use crate::fmu_support::*;
use nsa_fmi2::export::package::package_library;
use nsa_fmi2::import::{Fmu, InstanceOptions};

#[test]
fn packaged_fmus_run_through_the_importer_like_the_bare_libraries() {
    let dir = tempfile::tempdir().unwrap();
    let rel = release_dir();
    let c_fmu = package_library(&rel.join("libnsa_controller_fmu.so"), dir.path()).unwrap();
    let p_fmu = package_library(&rel.join("libnsa_plant_fmu.so"), dir.path()).unwrap();
    assert!(c_fmu.ends_with("NsaController.fmu") && p_fmu.ends_with("NsaRobot.fmu"));

    let exp = experiment("single-joint-sine");
    let (n, t0, ts) = (exp.n_joints(), exp.file.t0, exp.file.ts);
    let steps = 500;
    // Direct: the bare libraries.
    let direct: Vec<Vec<u64>> = {
        let (c, p) = pair(&exp, "tsm", "direct");
        (0..steps)
            .map(|k| master_step(&c, &p, n, t0 + k as f64 * ts, ts))
            .collect()
    };

    // Through the importer: same parameters, set by name from the same experiment.
    let cf = Fmu::open(&c_fmu).unwrap();
    let pf = Fmu::open(&p_fmu).unwrap();
    let opts = InstanceOptions::default();
    let ci = cf.instantiate("c", &opts).unwrap();
    let pi = pf.instantiate("p", &opts).unwrap();
    let cd = ci.description().clone();
    let pd = pi.description().clone();
    let vr = |md: &nsa_fmi2::description::ModelDescription, name: &str| {
        md.variable(name)
            .unwrap_or_else(|| panic!("no {name}"))
            .value_reference
    };
    // Parameters: replay what the direct pair was given, read back from it.
    let (c_ref, p_ref) = pair(&exp, "tsm", "params");
    for (inst, md, direct) in [(&ci, &cd, &c_ref), (&pi, &pd, &p_ref)] {
        for v in &md.model_variables {
            if v.causality != nsa_fmi2::description::Causality::Parameter {
                continue;
            }
            let r = v.value_reference;
            match v.kind.base_type() {
                nsa_fmi2::description::BaseType::Real => {
                    let x = direct.get_reals(&[r]);
                    inst.set_real(&[r], &x).unwrap();
                }
                nsa_fmi2::description::BaseType::Integer => {
                    let mut x = [0];
                    let s = unsafe {
                        (direct.lib.api.fmi2GetInteger)(direct.c, [r].as_ptr(), 1, x.as_mut_ptr())
                    };
                    direct.ok(s, "get integer");
                    inst.set_integer(&[r], &x).unwrap();
                }
                nsa_fmi2::description::BaseType::Boolean => {
                    let mut x = [0];
                    let s = unsafe {
                        (direct.lib.api.fmi2GetBoolean)(direct.c, [r].as_ptr(), 1, x.as_mut_ptr())
                    };
                    direct.ok(s, "get boolean");
                    inst.set_boolean(&[r], &x).unwrap();
                }
                _ => {}
            }
        }
    }
    for i in [&ci, &pi] {
        i.setup_experiment(None, t0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
    }
    let vrs =
        |md, prefix: &str| -> Vec<u32> { names(prefix, n).iter().map(|s| vr(md, s)).collect() };
    let (p_enc_l, p_enc_m, p_q, p_tau) = (
        vrs(&pd, "enc_l"),
        vrs(&pd, "enc_m"),
        vrs(&pd, "q_l"),
        vrs(&pd, "tau_m"),
    );
    let (c_enc_l, c_enc_m, c_tau) = (vrs(&cd, "enc_l"), vrs(&cd, "enc_m"), vrs(&cd, "tau_m"));
    let mut imported = Vec::new();
    let (mut yl, mut ym, mut q, mut u) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for k in 0..steps {
        let t = t0 + k as f64 * ts;
        pi.get_real(&p_enc_l, &mut yl).unwrap();
        pi.get_real(&p_enc_m, &mut ym).unwrap();
        pi.get_real(&p_q, &mut q).unwrap();
        ci.set_real(&c_enc_l, &yl).unwrap();
        ci.set_real(&c_enc_m, &ym).unwrap();
        ci.get_real(&c_tau, &mut u).unwrap();
        pi.set_real(&p_tau, &u).unwrap();
        ci.do_step(t, ts, true).unwrap();
        pi.do_step(t, ts, true).unwrap();
        imported.push(
            u.iter()
                .chain(q.iter())
                .map(|x| x.to_bits())
                .collect::<Vec<u64>>(),
        );
    }
    assert_eq!(imported, direct);
}
