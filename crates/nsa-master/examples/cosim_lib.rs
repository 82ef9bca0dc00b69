//! Runs a system file through the library (no CLI): `cargo run --release -p nsa-master
//! --example cosim_lib -- SYSTEM.toml [PRELOAD.so]`; prints the final values.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let sys = args
        .next()
        .ok_or("usage: cosim_lib SYSTEM.toml [PRELOAD.so]")?;
    let opts = nsa_master::RunOptions {
        preload: args.map(Into::into).collect(),
        log_to_stderr: true,
        ..Default::default()
    };
    let r = nsa_master::run_file(std::path::Path::new(&sys), &opts, &mut |_| {})?;
    println!(
        "{} steps in {:.6} s: {:?}",
        r.stats.steps, r.wall_s, r.final_values
    );
    Ok(())
}
