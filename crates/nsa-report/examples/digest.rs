//! `cargo run --release -p nsa-report --example digest -- DIR`: prints the digest lines
//! (`nsa_report::digest`) of an existing reproduction output directory, e.g. one written by an
//! older build that did not write `digests.sha256` itself.

fn main() -> std::process::ExitCode {
    let Some(dir) = std::env::args_os().nth(1) else {
        eprintln!("usage: digest DIR (a `nsa-cosim reproduce --out DIR` output directory)");
        return std::process::ExitCode::from(2);
    };
    match nsa_report::digest::digests_of_dir(std::path::Path::new(&dir)) {
        Ok(text) => {
            print!("{text}");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
