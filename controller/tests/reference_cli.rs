//! The book's command-line reference (`docs/reference/cli.md`) is what the
//! binary's clap definitions render: a flag added, renamed or re-documented
//! without `cargo xtask docs` fails here.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn the_cli_reference_page_matches_the_binary() {
    let out = Command::new(env!("CARGO_BIN_EXE_qimpc-cosim"))
        .arg("reference")
        .output()
        .expect("qimpc-cosim runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let generated = String::from_utf8(out.stdout).expect("UTF-8");
    let page = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/reference/cli.md");
    let committed = std::fs::read_to_string(&page).expect("docs/reference/cli.md exists");
    assert!(
        committed == generated,
        "docs/reference/cli.md differs from `qimpc-cosim reference`: run `cargo xtask docs` and \
         commit the page"
    );
    // Every visible subcommand has its section.
    for sub in [
        "circuit",
        "evaluate",
        "export-controller",
        "export-system",
        "cosim",
        "info",
    ] {
        assert!(
            generated.contains(&format!("## qimpc-cosim {sub}\n")),
            "{sub}"
        );
    }
    assert!(
        !generated.contains("## qimpc-cosim reference"),
        "the hidden command is left out"
    );
}
