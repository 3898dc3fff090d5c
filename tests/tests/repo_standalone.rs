//! The repository stands on its own: no file of it points at the `shared`
//! folder the project was started from (a user clones the repository
//! alone), the data and documents that replaced it are there, and every
//! relative link of its Markdown files names a file that exists.

use std::path::{Path, PathBuf};

use qimpc_integration::{golden_dir, workspace_root};

/// Folders that are built, installed or written by runs, not part of a clone.
const NOT_SOURCE: [&str; 6] = [
    "target",
    ".git",
    ".venv",
    "results",
    "__pycache__",
    "node_modules",
];

/// Every file of the checkout, outside [`NOT_SOURCE`] folders.
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        if NOT_SOURCE.iter().any(|n| name == *n) {
            continue;
        }
        if path.is_dir() {
            files(&path, out);
        } else {
            out.push(path);
        }
    }
}

fn repo_files() -> Vec<PathBuf> {
    let mut out = Vec::new();
    files(&workspace_root(), &mut out);
    assert!(out.len() > 50, "only {} files found", out.len());
    out
}

/// `needle` as the 1-based line numbers of `text` that contain it.
fn lines_with(text: &str, needle: &str) -> Vec<usize> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.contains(needle))
        .map(|(i, _)| i + 1)
        .collect()
}

#[test]
fn no_file_points_at_the_shared_folder_outside_the_repository() {
    // Spelled in parts so that this file does not match itself (nor
    // the hook's `git grep` for the folder, whose dots match any character).
    let needles = [
        concat!("..", "/", "shared"),
        concat!("shared", "/golden"),
        concat!("shared", "/spec"),
        concat!("shared", "/seed"),
        concat!("spec", "/plants.md"),
        concat!("spec", "/algorithm.md"),
    ];
    let root = workspace_root();
    let mut found = Vec::new();
    for path in repo_files() {
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue; // not text (an FMU archive, an image)
        };
        for needle in needles {
            for line in lines_with(&text, needle) {
                let rel = path.strip_prefix(&root).unwrap_or(&path);
                found.push(format!("{}:{line}: {needle}", rel.display()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "files that point outside the repository (use tests/data/golden/ and docs/):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_golden_data_and_the_specs_are_in_the_repository() {
    for name in ["circuits.json", "online.json", "README.md"] {
        let path = golden_dir().join(name);
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        assert!(text.len() > 1000, "{} is nearly empty", path.display());
    }
    for name in ["plants.md", "algorithm.md", "qi-mpc-paper.tex"] {
        let path = workspace_root().join("docs").join(name);
        assert!(path.is_file(), "{} is missing", path.display());
    }
}

/// The targets of the inline links `[text](target)` of a Markdown text.
fn link_targets(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            out.push((i + 1, after[..end].to_string()));
            rest = &after[end..];
        }
    }
    out
}

#[test]
fn every_relative_markdown_link_names_a_file_that_exists() {
    let root = workspace_root();
    let mut broken = Vec::new();
    let mut checked = 0;
    for path in repo_files() {
        if path.extension().is_none_or(|e| e != "md") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for (line, target) in link_targets(&text) {
            if target.contains("://") || target.starts_with('#') || target.starts_with("mailto:") {
                continue;
            }
            let file = target.split('#').next().unwrap_or_default();
            checked += 1;
            if !path.parent().unwrap().join(file).exists() {
                let rel = path.strip_prefix(&root).unwrap_or(&path);
                broken.push(format!("{}:{line}: {target}", rel.display()));
            }
        }
    }
    assert!(checked > 0, "no relative link found in any Markdown file");
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

/// The README's commands name files of the repository that exist (the
/// inputs they read; what they write, `models/*.fmu` and `results/`, and
/// the venvs the READMEs say how to make, aside).
#[test]
fn the_readme_commands_name_files_that_exist() {
    let root = workspace_root();
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let mut in_code = false;
    let mut checked = Vec::new();
    let mut missing = Vec::new();
    for line in readme.lines() {
        if line.starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if !in_code {
            continue;
        }
        let command = line.split('#').next().unwrap_or_default();
        for word in command.split_whitespace() {
            let word = word.rsplit('=').next().unwrap_or(word);
            if ["examples/", "tests/data/", "docs/", "bench/"]
                .iter()
                .any(|p| word.starts_with(p))
                && !word.contains("/.venv/")
            {
                checked.push(word.to_string());
                if !root.join(word).exists() {
                    missing.push(word.to_string());
                }
            }
        }
    }
    assert!(
        checked.iter().any(|w| w.starts_with("examples/")),
        "no example file found in the README's commands: {checked:?}"
    );
    assert!(
        missing.is_empty(),
        "README commands name missing files: {missing:?}"
    );
}

#[test]
fn link_targets_are_read_from_markdown() {
    let text = "see [a](docs/a.md) and [b](../b.md#x)\n[web](https://x.org)";
    assert_eq!(
        link_targets(text),
        [
            (1, "docs/a.md".to_string()),
            (1, "../b.md#x".to_string()),
            (2, "https://x.org".to_string())
        ]
    );
}
