//! `cargo xtask docs`: the book (`docs/`, mdBook) with its generated
//! reference pages.
//!
//! - `docs/reference/cli.md` from `qimpc-cosim reference` (clap's own
//!   definitions);
//! - `docs/reference/python.md` from the installed package's docstrings
//!   (`docs/reference/python_api.py`, after `maturin develop`);
//! - then `mdbook build docs` into `target/book/`, with mdBook installed at
//!   [`MDBOOK_VERSION`] into `target/tools/` the first time.
//!
//! Tests compare both generated pages with the code (`controller/tests/
//! reference_cli.rs`, `python/tests/test_reference.py`) and check every link
//! of the book (`tests/tests/docs_book.rs`); `cargo xtask test` builds the
//! book, so CI fails on a book that does not build.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail};

/// The mdBook release the book is built with (pinned; its `search` feature
/// only: no server, no file watcher).
pub const MDBOOK_VERSION: &str = "0.5.4";

/// Regenerates the reference pages and builds the book.
pub fn task(root: &Path, python: &Path) -> anyhow::Result<()> {
    let cli = cli_reference(root)?;
    let page = root.join("docs/reference/cli.md");
    std::fs::write(&page, cli).with_context(|| format!("writing {}", page.display()))?;
    println!("{}", page.display());
    super::maturin_develop(root, python)?;
    super::run(
        Command::new(python)
            .current_dir(root)
            .args(["docs/reference/python_api.py", "--write"]),
    )?;
    build(root)
}

/// Builds the book as it is (no page regenerated) into `target/book/`.
pub fn build(root: &Path) -> anyhow::Result<()> {
    let mdbook = mdbook(root)?;
    let out = root.join("target/book");
    super::run(
        Command::new(&mdbook)
            .current_dir(root)
            .args(["build", "docs", "--dest-dir"])
            .arg(&out),
    )
    .context("building the book (docs/SUMMARY.md lists its pages)")?;
    println!("book: {}", out.join("index.html").display());
    Ok(())
}

/// `qimpc-cosim reference` of a freshly built debug binary.
fn cli_reference(root: &Path) -> anyhow::Result<String> {
    super::run(Command::new(env!("CARGO")).current_dir(root).args([
        "build",
        "--quiet",
        "-p",
        "qimpc",
        "--bin",
        "qimpc-cosim",
    ]))?;
    let bin = super::target_dir(root).join("debug").join("qimpc-cosim");
    let out = Command::new(&bin)
        .arg("reference")
        .output()
        .with_context(|| format!("could not start {}", bin.display()))?;
    if !out.status.success() {
        bail!(
            "{} reference failed: {}",
            bin.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    String::from_utf8(out.stdout).context("qimpc-cosim reference printed non-UTF-8")
}

/// `target/tools/bin/mdbook` at [`MDBOOK_VERSION`], installed if missing.
fn mdbook(root: &Path) -> anyhow::Result<PathBuf> {
    let tools = super::target_dir(root).join("tools");
    let bin = tools.join("bin").join("mdbook");
    let installed = Command::new(&bin)
        .arg("--version")
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).contains(MDBOOK_VERSION))
        .unwrap_or(false);
    if !installed {
        eprintln!(
            "installing mdBook {MDBOOK_VERSION} into {} (once)",
            tools.display()
        );
        super::run(
            Command::new(env!("CARGO"))
                .args(["install", "mdbook", "--locked", "--version", MDBOOK_VERSION])
                .args(["--no-default-features", "--features", "search", "--root"])
                .arg(&tools),
        )
        .context("installing mdBook")?;
    }
    Ok(bin)
}
