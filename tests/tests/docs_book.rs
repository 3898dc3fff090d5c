//! The book (`docs/`, mdBook): every page is in `docs/SUMMARY.md` and every
//! entry there exists, and every link between Markdown files of the
//! repository that names an anchor names a heading that exists.
//! (`repo_standalone` checks that every relative link names a file.)

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use qimpc_integration::markdown::{anchors, links};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The Markdown files below `dir`, relative to it.
fn pages(dir: &Path, rel: &Path, out: &mut BTreeSet<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let entry = entry.unwrap();
        let path = entry.path();
        let rel = rel.join(entry.file_name());
        if path.is_dir() {
            pages(&path, &rel, out);
        } else if path.extension().is_some_and(|e| e == "md") {
            out.insert(rel);
        }
    }
}

#[test]
fn every_page_of_the_book_is_in_the_summary_and_back() {
    let docs = root().join("docs");
    let summary = std::fs::read_to_string(docs.join("SUMMARY.md")).unwrap();
    let listed: BTreeSet<PathBuf> = links(&summary)
        .into_iter()
        .map(|(_, t)| PathBuf::from(t))
        .collect();
    let mut found = BTreeSet::new();
    pages(&docs, Path::new(""), &mut found);
    found.remove(Path::new("SUMMARY.md"));
    let missing: Vec<_> = listed.difference(&found).collect();
    let unlisted: Vec<_> = found.difference(&listed).collect();
    assert!(
        missing.is_empty(),
        "SUMMARY.md lists pages that do not exist: {missing:?}"
    );
    assert!(
        unlisted.is_empty(),
        "pages not in docs/SUMMARY.md: {unlisted:?}"
    );
    assert!(listed.len() >= 20, "the book has {} pages", listed.len());
}

#[test]
fn every_anchor_of_a_link_between_pages_exists() {
    let root = root();
    let mut files = BTreeSet::new();
    pages(&root.join("docs"), Path::new("docs"), &mut files);
    files.insert(PathBuf::from("README.md"));
    let mut broken = Vec::new();
    let mut checked = 0;
    for rel in &files {
        let path = root.join(rel);
        let text = std::fs::read_to_string(&path).unwrap();
        for (line, target) in links(&text) {
            if target.contains("://") {
                continue;
            }
            let Some((file, anchor)) = target.split_once('#') else {
                continue;
            };
            let target_path = if file.is_empty() {
                path.clone()
            } else {
                path.parent().unwrap().join(file)
            };
            if target_path.extension().is_none_or(|e| e != "md") {
                continue;
            }
            let Ok(target_text) = std::fs::read_to_string(&target_path) else {
                continue; // a missing file is repo_standalone's to report
            };
            checked += 1;
            if !anchors(&target_text).iter().any(|a| a == anchor) {
                broken.push(format!("{}:{line}: {target}", rel.display()));
            }
        }
    }
    assert!(checked > 0, "no link with an anchor found");
    assert!(
        broken.is_empty(),
        "links to headings that do not exist:\n{}",
        broken.join("\n")
    );
}
