//! The book's command-line page (`docs/src/reference/cli.md`) names every command that
//! `nsa-cosim --help` lists, in a section of its own headed ``## `nsa-cosim COMMAND` ``, and
//! every flag that the top-level help and each command's `--help` print (each command's flags
//! in its section), so the reference cannot fall behind the binary.

use std::path::Path;
use std::process::Command;

const PAGE: &str = "docs/src/reference/cli.md";

fn help(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
        .args(args)
        .arg("--help")
        .output()
        .expect("nsa-cosim runs");
    assert!(out.status.success(), "nsa-cosim {args:?} --help failed");
    String::from_utf8(out.stdout).expect("UTF-8 help")
}

/// The lines of the help section headed `title` (`Commands:`, `Options:`), up to the next
/// blank line.
fn help_section<'a>(help: &'a str, title: &'static str) -> impl Iterator<Item = &'a str> {
    help.lines()
        .skip_while(move |l| l.trim() != title)
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
}

/// The commands the top-level help lists.
fn commands(help: &str) -> Vec<String> {
    help_section(help, "Commands:")
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_string)
        .collect()
}

/// The flags (`--long` and `-s`) of a help text's `Options:` section: the lines that start,
/// indented by at most 6 spaces, with `-` (the descriptions of clap's long help are indented
/// further).
fn flags(help: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in help_section(help, "Options:") {
        let trimmed = line.trim_start();
        if line.len() - trimmed.len() > 6 || !trimmed.starts_with('-') {
            continue;
        }
        let spec = trimmed.split("  ").next().unwrap_or_default();
        for part in spec.split(", ") {
            let flag = part.split([' ', '=']).next().unwrap_or_default();
            if flag.starts_with('-') {
                out.push(flag.to_string());
            }
        }
    }
    out
}

/// The page's section of `command`: from its heading to the next `## ` heading.
fn page_section<'a>(page: &'a str, command: &str) -> Option<&'a str> {
    let heading = format!("\n## `nsa-cosim {command}`\n");
    let start = page.find(&heading)? + heading.len();
    let end = page[start..]
        .find("\n## ")
        .map_or(page.len(), |e| start + e);
    Some(&page[start..end])
}

/// Whether `text` has `flag` as a whole word (`--out` is not found in `--output`, nor `-h` in
/// `--help`).
fn mentions(text: &str, flag: &str) -> bool {
    let word = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
    text.match_indices(flag).any(|(i, _)| {
        !text[..i].chars().next_back().is_some_and(word)
            && !text[i + flag.len()..].chars().next().is_some_and(word)
    })
}

/// What the page lacks: a command without its section, a top-level flag missing before the
/// first section, a command's flag missing from its section.
fn missing(page: &str, top_help: &str, command_helps: &[(String, String)]) -> Vec<String> {
    let mut missing = Vec::new();
    let intro = page.split("\n## ").next().unwrap_or_default();
    for flag in flags(top_help) {
        if !mentions(intro, &flag) {
            missing.push(format!("top-level flag {flag}"));
        }
    }
    for command in commands(top_help) {
        let Some(section) = page_section(page, &command) else {
            missing.push(format!(
                "command {command} (no section ## `nsa-cosim {command}`)"
            ));
            continue;
        };
        for (_, help) in command_helps.iter().filter(|(c, _)| *c == command) {
            for flag in flags(help) {
                if !mentions(section, &flag) {
                    missing.push(format!("{command} {flag}"));
                }
            }
        }
    }
    missing
}

#[test]
fn every_command_and_flag_of_the_help_is_in_the_cli_reference() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let page = std::fs::read_to_string(root.join(PAGE)).expect("the CLI reference page");
    let top = help(&[]);
    let commands = commands(&top);
    assert!(commands.len() >= 8, "commands in the help: {commands:?}");
    // `help` has no --help of its own (clap's `help` command takes command names).
    let helps: Vec<(String, String)> = commands
        .iter()
        .filter(|c| *c != "help")
        .map(|c| (c.clone(), help(&[c])))
        .collect();
    assert!(helps
        .iter()
        .any(|(_, h)| flags(h).contains(&"--divergence-limit".to_string())));
    let missing = missing(&page, &top, &helps);
    assert!(missing.is_empty(), "{PAGE} lacks: {}", missing.join("; "));
}

#[test]
fn a_page_without_a_flag_or_a_command_is_caught() {
    let top = "Usage: x [COMMAND]\n\nCommands:\n  run   Run\n  fmu   Build\n\nOptions:\n  -h, --help     Print help\n  -V, --version  Print version\n";
    let run = "Usage: x run [OPTIONS]\n\nOptions:\n      --stop <STOP>\n          Stop time\n      --out <OUT>  Output\n  -h, --help  Print help\n";
    let helps = vec![("run".to_string(), run.to_string())];
    assert_eq!(flags(run), ["--stop", "--out", "-h", "--help"]);
    let page = "# CLI\n\n`-h`, `--help`, `-V`, `--version`\n\n## `nsa-cosim run`\n\n`--stop`, `--out`, `-h`, `--help`\n\n## `nsa-cosim fmu`\n\nnothing\n";
    assert!(missing(page, top, &helps).is_empty());
    let without_out = page.replace("`--out`, ", "`--output`, ");
    assert_eq!(missing(&without_out, top, &helps), ["run --out"]);
    let without_fmu = page.replace("## `nsa-cosim fmu`", "## fmu");
    assert_eq!(missing(&without_fmu, top, &helps).len(), 1);
    let without_version = page.replace("`--version`", "`--v`");
    assert_eq!(
        missing(&without_version, top, &helps),
        ["top-level flag --version"]
    );
    // a flag mentioned only in another command's section does not count
    let elsewhere = page
        .replace("`--stop`, ", "")
        .replace("nothing", "`--stop`");
    assert_eq!(missing(&elsewhere, top, &helps), ["run --stop"]);
}
