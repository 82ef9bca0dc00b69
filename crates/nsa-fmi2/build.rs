//! Compiles the variadic logger shim of the importer (`csrc/logger.c`, see `src/import/logger.rs`);
//! nothing to build for the export side alone (feature `import` off).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    #[cfg(feature = "import")]
    {
        println!("cargo:rerun-if-changed=csrc/logger.c");
        cc::Build::new()
            .file("csrc/logger.c")
            .warnings(true)
            .compile("nsa_fmi2_logger");
    }
}
