//! Compiles the variadic logger shim of the importer (`csrc/logger.c`, see `src/import/logger.rs`).

fn main() {
    println!("cargo:rerun-if-changed=csrc/logger.c");
    cc::Build::new()
        .file("csrc/logger.c")
        .warnings(true)
        .compile("nsa_fmi2_logger");
}
