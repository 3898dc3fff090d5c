//! A fuzzing harness on stable Rust: seeded mutation of real inputs, each
//! case run as a `qimpc-cosim` subprocess.
//!
//! Eight targets, each mutating what the project really reads:
//! - [`Target::Archive`]: the plant FMUs and the foreign C fixture, as zip
//!   archives: entry names (`..`, absolute, NUL, backslashes, repeats),
//!   symbolic links, dropped and clashing entries, many entries, raw byte
//!   flips and truncation; run through `info`, `simulate` and the main job.
//! - [`Target::Description`]: the plants' `modelDescription.xml`: attribute
//!   values from a dictionary of hostile numbers and names, dropped,
//!   repeated and swapped lines, deep nesting, a DTD, truncation, byte
//!   flips; repackaged with the plant's library, run through `info` and
//!   `simulate`.
//! - [`Target::Config`]: `models/*.toml`: values replaced, lines dropped or
//!   repeated, unknown keys, truncation; run through the main job.
//! - [`Target::Flags`]: the main job's and `simulate`'s flags with hostile
//!   values, and hostile `--input-file` tables.
//!
//! - [`Target::Controller`], [`Target::Ssp`], [`Target::Policy`],
//!   [`Target::Fmi3`]: controller FMUs' resources, SSP archives, policy
//!   files and FMI 3.0 descriptions (see `more`).
//!
//! Each case runs in its own process, in its own folder (working folder
//! `work/`, `TMPDIR` `tmp/`, inputs `in/`), under a timeout and an address
//! space limit ([`AS_LIMIT`]); the outcome is classified from the exit
//! status (`wait4` also gives the child's peak RSS): a clean `error:` exit
//! (1 or 2), accepted (0), a panic (101 or "panicked"), a signal (abort,
//! stack overflow, SIGSEGV), a timeout, or an escape (anything written in
//! the case folder outside `work/` and `tmp/`).
//!
//! Runs of the main job are kept short with `--steps 2 --iterations 1
//! --warmup 1 --seeds 1 --episodes 1` (each left out when the case mutates
//! that very setting), and `simulate` runs with `--max-rows 20000`: values
//! whose only effect is a long run are excluded that way. Without
//! [`Options::extreme_sizes`] the size settings (layers, qubits, horizon,
//! iterations, steps, seeds, shots, episodes, epsilon) only get small or
//! malformed values (and `--epsilon` no value below 0.2); with it they
//! also get huge ones (1e6, 1e9, `i64::MAX`, 24 qubits, epsilon 1e-3 and
//! 1e-9), which only the validation of the run's configuration can refuse.

use std::ffi::OsString;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod more;

/// The address-space limit of each case (4 GiB): an allocation beyond it
/// fails (the process aborts: counted as a signal) instead of taking the
/// machine's memory.
pub const AS_LIMIT: u64 = 4 << 30;

/// The peak RSS above which a case counts as a blow-up (1 GiB).
pub const RSS_LIMIT_KIB: u64 = 1 << 20;

/// What is mutated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// FMU archives (structure and bytes).
    Archive,
    /// `modelDescription.xml` text.
    Description,
    /// Experiment TOMLs.
    Config,
    /// Command-line flags and input tables.
    Flags,
    /// Controller FMUs' resources (`more`).
    Controller,
    /// SSP archives.
    Ssp,
    /// Policy files.
    Policy,
    /// FMI 3.0 descriptions.
    Fmi3,
}

impl Target {
    /// All eight.
    pub const ALL: [Target; 8] = [
        Target::Archive,
        Target::Description,
        Target::Config,
        Target::Flags,
        Target::Controller,
        Target::Ssp,
        Target::Policy,
        Target::Fmi3,
    ];

    /// The name used in reports and `--target`.
    pub fn name(self) -> &'static str {
        match self {
            Target::Archive => "archive",
            Target::Description => "description",
            Target::Config => "config",
            Target::Flags => "flags",
            Target::Controller => "controller",
            Target::Ssp => "ssp",
            Target::Policy => "policy",
            Target::Fmi3 => "fmi3",
        }
    }

    /// Whether the target's corpus is [`more`]'s (made by the binary).
    fn needs_more(self) -> bool {
        matches!(
            self,
            Target::Controller | Target::Ssp | Target::Policy | Target::Fmi3
        )
    }

    fn salt(self) -> u64 {
        match self {
            Target::Archive => 0x0a5c_0001,
            Target::Description => 0x0de5_0002,
            Target::Config => 0x0c0f_0003,
            Target::Flags => 0x0f1a_0004,
            Target::Controller => 0x0c71_0005,
            Target::Ssp => 0x055b_0006,
            Target::Policy => 0x0b01_0007,
            Target::Fmi3 => 0x0f13_0008,
        }
    }
}

/// How much to run.
#[derive(Debug, Clone, Copy)]
pub enum Budget {
    /// This many cases per target.
    Cases(usize),
    /// Until then, the targets taking turns.
    Until(Instant),
}

/// A harness run.
#[derive(Debug, Clone)]
pub struct Options {
    /// The seed: case `i` of target `t` is reproducible from (seed, t, i).
    pub seed: u64,
    /// How much to run.
    pub budget: Budget,
    /// The targets.
    pub targets: Vec<Target>,
    /// The `qimpc-cosim` binary.
    pub cosim: PathBuf,
    /// The per-case timeout.
    pub timeout: Duration,
    /// Also give size settings huge values (see the module docs).
    pub extreme_sizes: bool,
    /// Cases run at the same time.
    pub jobs: usize,
    /// Where each bad case is kept (inputs, arguments, standard error).
    pub failures: PathBuf,
    /// Scratch space.
    pub scratch: PathBuf,
    /// Print each case's outcome and error line, and keep every case folder.
    pub verbose: bool,
}

/// The outcome of one case.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Exit 1 or 2 with an `error:` line.
    CleanError,
    /// Exit 0.
    Accepted,
    /// Exit 101 or a panic message.
    Panic,
    /// Killed by a signal (not the timeout's).
    Signal(i32),
    /// Still running at the timeout.
    Timeout,
    /// A file appeared outside `work/` and `tmp/`.
    Escape(String),
    /// Another exit status, or an exit 1/2 without an `error:` line.
    Unexpected(i32),
}

impl Outcome {
    /// Whether the outcome fails the run.
    pub fn is_bad(&self) -> bool {
        !matches!(self, Outcome::CleanError | Outcome::Accepted)
    }
}

/// The counts of one target.
#[derive(Debug, Clone, Default)]
pub struct Counts {
    /// Cases run.
    pub cases: usize,
    /// Clean errors.
    pub clean_errors: usize,
    /// Accepted.
    pub accepted: usize,
    /// Panics.
    pub panics: usize,
    /// Signals.
    pub signals: usize,
    /// Timeouts.
    pub timeouts: usize,
    /// Escapes and unexpected exits.
    pub other: usize,
    /// Cases over [`RSS_LIMIT_KIB`].
    pub over_rss: usize,
    /// The largest peak RSS of a case (KiB).
    pub peak_rss_kib: u64,
}

/// One bad case.
#[derive(Debug, Clone)]
pub struct Bad {
    /// The target.
    pub target: Target,
    /// The case index (with the seed: reproducible).
    pub case: usize,
    /// What happened.
    pub outcome: Outcome,
    /// Its peak RSS (KiB).
    pub rss_kib: u64,
    /// The command line.
    pub args: Vec<String>,
    /// The end of its standard error.
    pub stderr: String,
    /// Where its inputs were kept.
    pub kept: PathBuf,
}

/// What a run found.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Per target, in [`Options::targets`] order.
    pub counts: Vec<(Target, Counts)>,
    /// Every bad case.
    pub bad: Vec<Bad>,
}

impl Report {
    /// Whether any case failed.
    pub fn failed(&self) -> bool {
        !self.bad.is_empty()
    }

    /// The table of counts.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<12} {:>6} {:>7} {:>8} {:>6} {:>7} {:>8} {:>5} {:>8} {:>12}\n",
            "target",
            "cases",
            "errors",
            "accepted",
            "panics",
            "signals",
            "timeouts",
            "other",
            "over-rss",
            "peak RSS MiB"
        );
        for (t, c) in &self.counts {
            s.push_str(&format!(
                "{:<12} {:>6} {:>7} {:>8} {:>6} {:>7} {:>8} {:>5} {:>8} {:>12.1}\n",
                t.name(),
                c.cases,
                c.clean_errors,
                c.accepted,
                c.panics,
                c.signals,
                c.timeouts,
                c.other,
                c.over_rss,
                c.peak_rss_kib as f64 / 1024.0
            ));
        }
        for b in &self.bad {
            s.push_str(&format!(
                "BAD {} case {}: {:?} (peak {} MiB)\n  qimpc-cosim {}\n  kept in {}\n  {}\n",
                b.target.name(),
                b.case,
                b.outcome,
                b.rss_kib / 1024,
                b.args.join(" "),
                b.kept.display(),
                b.stderr.trim().replace('\n', "\n  ")
            ));
        }
        s
    }
}

/// The real inputs that are mutated.
struct Corpus {
    /// Plant FMUs: (id, archive entries, TOML text).
    plants: Vec<(String, Vec<ZipEntry>, String)>,
    /// The foreign C fixture's entries.
    foreign: Vec<ZipEntry>,
    /// The corpus of the later targets, when any of them runs.
    more: Option<more::Corpus>,
}

#[derive(Debug, Clone)]
enum ZipEntry {
    File(String, Vec<u8>),
    Dir(String),
    Link(String, String),
}

fn read_entries(path: &Path) -> Vec<ZipEntry> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut zip = zip::ZipArchive::new(file).expect("a base archive is a zip");
    (0..zip.len())
        .map(|i| {
            let mut e = zip.by_index(i).expect("a base entry reads");
            let name = e.name().to_string();
            if e.is_dir() {
                ZipEntry::Dir(name)
            } else {
                let mut bytes = vec![];
                e.read_to_end(&mut bytes).expect("a base entry reads");
                ZipEntry::File(name, bytes)
            }
        })
        .collect()
}

fn write_entries(path: &Path, entries: &[ZipEntry]) {
    let file = std::fs::File::create(path).expect("writing a case");
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .large_file(false);
    for e in entries {
        // The writer refuses a few names (repeats); such a case keeps the
        // entries written so far.
        let ok = match e {
            ZipEntry::File(n, b) => {
                zip.start_file(n.as_str(), opts).is_ok() && zip.write_all(b).is_ok()
            }
            ZipEntry::Dir(n) => zip.add_directory(n.as_str(), opts).is_ok(),
            ZipEntry::Link(n, t) => zip.add_symlink(n.as_str(), t.as_str(), opts).is_ok(),
        };
        if !ok {
            break;
        }
    }
    let _ = zip.finish();
}

/// Numbers as text, hostile to parsers and to the code behind them.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1",
    "2",
    "NaN",
    "nan",
    "INF",
    "-INF",
    "inf",
    "1e309",
    "-1e309",
    "1e-300",
    "5e-324",
    "1e300",
    "4294967295",
    "4294967296",
    "2147483648",
    "-2147483649",
    "9223372036854775807",
    "18446744073709551616",
    "0x10",
    "1_0",
    " 1",
    "1.5",
    "",
    "+",
    ".",
];

/// Names and text.
const NAMES: &[&str] = &[
    "",
    "x",
    "../../x",
    "/etc/passwd",
    "a/b",
    "..",
    ".",
    "T1",
    "P1",
    "dt",
    "method",
    "é",
    "&amp;",
    "&lt;",
    "\"",
    "<",
    "%s%s%s%n",
    "{",
    "\\",
    "room",
    "2.0",
    "1.0",
    "3.0",
];

/// Random text of the dictionaries, or a long run.
fn hostile_text(rng: &mut ChaCha8Rng) -> String {
    match rng.random_range(0..10) {
        0 => "A".repeat(rng.random_range(100..20_000)),
        1..=5 => NUMBERS.choose(rng).unwrap().to_string(),
        _ => NAMES.choose(rng).unwrap().to_string(),
    }
}

/// The byte spans of the values of `attr="value"` in `text`.
fn attribute_values(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = vec![];
    let mut i = 0;
    while i + 1 < text.len() {
        if text[i] == b'=' && text[i + 1] == b'"' {
            let start = i + 2;
            if let Some(len) = text[start..].iter().position(|&c| c == b'"') {
                out.push((start, start + len));
                i = start + len + 1;
                continue;
            }
        }
        i += 1;
    }
    out
}

fn line_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = vec![];
    let mut start = 0;
    for (i, &c) in text.iter().enumerate() {
        if c == b'\n' {
            out.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < text.len() {
        out.push((start, text.len()));
    }
    out
}

/// Common text mutations: drop, repeat or swap a line, truncate, flip bytes.
fn mutate_lines(rng: &mut ChaCha8Rng, text: &mut Vec<u8>) {
    let lines = line_spans(text);
    if lines.is_empty() {
        return;
    }
    match rng.random_range(0..6) {
        0 => {
            let (a, b) = *lines.choose(rng).unwrap();
            text.drain(a..b);
        }
        1 => {
            let (a, b) = *lines.choose(rng).unwrap();
            let line = text[a..b].to_vec();
            let n = if rng.random_bool(0.2) {
                rng.random_range(2..2000)
            } else {
                1
            };
            for _ in 0..n {
                text.splice(b..b, line.iter().copied());
            }
        }
        2 => {
            let (a, b) = *lines.choose(rng).unwrap();
            let (c, d) = *lines.choose(rng).unwrap();
            if b <= c {
                let first = text[a..b].to_vec();
                let second = text[c..d].to_vec();
                text.splice(c..d, first);
                text.splice(a..b, second);
            }
        }
        3 => {
            let cut = rng.random_range(0..text.len());
            text.truncate(cut);
        }
        _ => {
            for _ in 0..rng.random_range(1..8) {
                let i = rng.random_range(0..text.len());
                text[i] ^= 1 << rng.random_range(0..8);
            }
        }
    }
}

fn mutate_description(rng: &mut ChaCha8Rng, xml: &mut Vec<u8>) {
    for _ in 0..rng.random_range(1..4) {
        match rng.random_range(0..10) {
            0..=3 => {
                let spans = attribute_values(xml);
                if let Some(&(a, b)) = spans.choose(rng) {
                    let v = hostile_text(rng);
                    xml.splice(a..b, v.into_bytes());
                }
            }
            4 => {
                // Deep nesting, below and above the limit.
                let n = *[10usize, 255, 300, 5_000, 40_000].choose(rng).unwrap();
                let lines = line_spans(xml);
                if let Some(&(a, _)) = lines.get(rng.random_range(0..lines.len().max(1))) {
                    let deep = format!("{}{}", "<a>".repeat(n), "</a>".repeat(n));
                    xml.splice(a..a, deep.into_bytes());
                }
            }
            5 => {
                let dtd = "<!DOCTYPE r [<!ENTITY a \"aaaaaaaaaa\"><!ENTITY b \"&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;\"><!ENTITY c \"&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;\">]>\n";
                let at = xml.windows(2).position(|w| w == b"?>").map_or(0, |p| p + 2);
                xml.splice(at..at, dtd.bytes());
            }
            _ => mutate_lines(rng, xml),
        }
    }
}

/// The spans of the values of `key = value` in a TOML text, with the key.
fn toml_values(text: &str) -> Vec<(String, usize, usize)> {
    let b = text.as_bytes();
    let mut out = vec![];
    let mut i = 0;
    while i + 2 < b.len() {
        if &b[i..i + 3] == b" = " {
            let key_end = i;
            let key_start = text[..key_end]
                .char_indices()
                .rev()
                .find(|(_, c)| !(c.is_alphanumeric() || *c == '_'))
                .map_or(0, |(p, c)| p + c.len_utf8());
            let key = text[key_start..key_end].to_string();
            let start = i + 3;
            let mut depth = 0i32;
            let mut end = start;
            let mut in_str = false;
            while end < b.len() {
                let c = b[end];
                if in_str {
                    if c == b'"' {
                        in_str = false;
                    }
                } else if c == b'"' {
                    in_str = true;
                } else if c == b'[' || c == b'{' {
                    depth += 1;
                } else if c == b']' || c == b'}' {
                    if depth == 0 {
                        break;
                    }
                    depth -= 1;
                } else if depth == 0 && (c == b',' || c == b'\n' || c == b'#') {
                    break;
                }
                end += 1;
            }
            let value = text[start..end].trim_end();
            if !key.is_empty() && !value.is_empty() {
                out.push((key, start, start + value.len()));
            }
            i = start;
            continue;
        }
        i += 1;
    }
    out
}

/// Keys whose only hazard is their size (see [`Options::extreme_sizes`]).
const SIZE_KEYS: &[&str] = &[
    "layers",
    "qubits",
    "horizon",
    "iterations",
    "warmup_iterations",
    "steps",
    "seeds",
    "shots",
    "episodes",
    "epsilon",
    "delta",
];

const TOML_VALUES: &[&str] = &[
    "0",
    "-1",
    "1",
    "1.5",
    "-0.0",
    "nan",
    "inf",
    "-inf",
    "+inf",
    "1e308",
    "-1e308",
    "1e-320",
    "\"x\"",
    "\"\"",
    "true",
    "[]",
    "{}",
    "[1, 2, 3]",
    "[\"T1\", \"T1\"]",
    "{ T1 = 1.0 }",
    "{ kind = \"x\" }",
    "{ kind = \"adam\" }",
    "{ kind = \"sgd\" }",
    "{ kind = \"constant\", lr = -1.0 }",
    "{ kind = \"constant\", lr = nan }",
    "{ T1 = { min = 24.0, max = 20.0 } }",
    "{ T9 = 1.0 }",
    "\"online\"",
    "\"classical\"",
    "\"receding\"",
    "\"clip\"",
    "\"scale\"",
    "\"../../escape\"",
    "\"/tmp/qimpc-fuzz-escape\"",
];

const SMALL_SIZES: &[&str] = &["0", "1", "2", "3", "-1"];
const HUGE_SIZES: &[&str] = &[
    "1000000",
    "1000000000",
    "9223372036854775807",
    "1000000000000000000",
    "24",
    "30",
];
const FLOATS: &[&str] = &[
    "0.0", "-0.0", "-1.0", "0.5", "2.0", "100.0", "nan", "inf", "-inf", "1e308", "-1e308", "1e-320",
];
const SMALL_FLOATS: &[&str] = &["0.0", "-1.0", "0.5", "0.1", "2.0", "nan", "inf"];
const STRINGS: &[&str] = &[
    "\"\"",
    "\"x\"",
    "\"T1\"",
    "\"P1\"",
    "\"online\"",
    "\"classical\"",
    "\"receding\"",
    "\"clip\"",
    "\"scale\"",
    "\"adam\"",
    "\"../../escape\"",
    "\"/tmp/qimpc-fuzz-escape\"",
    "\"rxyz\"",
    "\"ring\"",
    "\"é\"",
];

/// A replacement for `value` of setting `key`: mostly of the same TOML
/// type (so that the case gets past the typed parse), sometimes any.
fn toml_replacement(rng: &mut ChaCha8Rng, key: &str, value: &str, extreme: bool) -> &'static str {
    let is_int = value.bytes().all(|c| c.is_ascii_digit() || c == b'-');
    let is_float = !is_int && value.parse::<f64>().is_ok();
    let size = SIZE_KEYS.contains(&key);
    if rng.random_bool(0.15) {
        return TOML_VALUES.choose(rng).unwrap();
    }
    let pool = if is_int && size {
        if extreme && rng.random_bool(0.5) {
            HUGE_SIZES
        } else {
            SMALL_SIZES
        }
    } else if is_int {
        &[
            "0",
            "1",
            "-1",
            "2",
            "7",
            "1000",
            "-2147483649",
            "4294967296",
        ]
    } else if is_float && size {
        if extreme && rng.random_bool(0.5) {
            &["1e-9", "1e-12", "1e-300"]
        } else {
            SMALL_FLOATS
        }
    } else if is_float {
        FLOATS
    } else if value.starts_with('"') {
        STRINGS
    } else {
        TOML_VALUES
    };
    pool.choose(rng).unwrap()
}

/// Mutates a TOML; returns the keys whose values were replaced.
fn mutate_config(rng: &mut ChaCha8Rng, toml: &mut String, extreme: bool) -> Vec<String> {
    let mut keys = vec![];
    for _ in 0..rng.random_range(1..4) {
        match rng.random_range(0..10) {
            0..=7 => {
                let spans = toml_values(toml);
                if let Some((key, a, b)) = spans.choose(rng).cloned() {
                    let v = toml_replacement(rng, &key, &toml[a..b], extreme);
                    toml.replace_range(a..b, v);
                    keys.push(key);
                }
            }
            8 => {
                let key = *["bogus", "parameters", "seeds", "steps"]
                    .choose(rng)
                    .unwrap();
                let v = TOML_VALUES.choose(rng).unwrap();
                toml.insert_str(0, &format!("{key} = {v}\n"));
                keys.push(key.to_string());
            }
            _ => {
                let mut bytes = std::mem::take(toml).into_bytes();
                mutate_lines(rng, &mut bytes);
                *toml = String::from_utf8_lossy(&bytes).into_owned();
            }
        }
    }
    keys
}

/// The mode a TOML asks for (receding when unclear).
fn toml_mode(toml: &str) -> &'static str {
    for line in toml.lines() {
        if let Some(v) = line.trim().strip_prefix("mode = ") {
            return match v.trim_matches('"') {
                "online" => "online",
                "classical" => "classical",
                _ => "receding",
            };
        }
    }
    "receding"
}

/// The flags that keep a main-job run short, except for `mutated` settings.
fn short_run(mode: &str, mutated: &[String]) -> Vec<String> {
    let mut out = vec![];
    let mut add = |key: &str, flag: &str, value: &str, modes: &[&str]| {
        if modes.contains(&mode) && !mutated.iter().any(|k| k == key) {
            out.push(flag.to_string());
            out.push(value.to_string());
        }
    };
    let all = ["online", "receding", "classical"];
    add("steps", "--steps", "2", &all);
    add("seeds", "--seeds", "1", &all);
    add("iterations", "--iterations", "1", &["receding"]);
    add("warmup_iterations", "--warmup", "1", &["receding"]);
    add("episodes", "--episodes", "1", &["online"]);
    out
}

/// Builds one case in `dir/in`; returns the arguments of `qimpc-cosim`.
fn build_case(
    target: Target,
    rng: &mut ChaCha8Rng,
    corpus: &Corpus,
    dir: &Path,
    extreme: bool,
) -> Vec<OsString> {
    if let (true, Some(more)) = (target.needs_more(), &corpus.more) {
        return more::build_case(target, rng, more, dir, extreme);
    }
    let input = dir.join("in");
    let work = dir.join("work");
    let s = |p: &Path| p.as_os_str().to_os_string();
    let o = |t: &str| OsString::from(t);
    let plant = corpus.plants.choose(rng).expect("plants");
    match target {
        Target::Archive => {
            let use_foreign = rng.random_bool(0.3);
            let mut entries = if use_foreign {
                corpus.foreign.clone()
            } else {
                plant.1.clone()
            };
            mutate_archive(rng, &mut entries);
            let fmu = input.join("case.fmu");
            write_entries(&fmu, &entries);
            if rng.random_bool(0.3) {
                let mut bytes = std::fs::read(&fmu).expect("the case");
                if !bytes.is_empty() {
                    if rng.random_bool(0.3) {
                        let cut = rng.random_range(0..bytes.len());
                        bytes.truncate(cut);
                    } else {
                        for _ in 0..rng.random_range(1..16) {
                            let i = rng.random_range(0..bytes.len());
                            bytes[i] ^= 1 << rng.random_range(0..8);
                        }
                    }
                }
                std::fs::write(&fmu, bytes).expect("the case");
            }
            match rng.random_range(0..3) {
                0 => vec![o("info"), s(&fmu)],
                1 => vec![
                    o("simulate"),
                    s(&fmu),
                    o("--stop-time"),
                    o("0.2"),
                    o("--max-rows"),
                    o("20000"),
                    o("--output-file"),
                    s(&work.join("out.csv")),
                ],
                _ => {
                    if !use_foreign {
                        std::fs::write(input.join("case.toml"), &plant.2).expect("the case");
                    }
                    let mut a = vec![
                        o("--fmu"),
                        s(&fmu),
                        o("--quiet"),
                        o("--out"),
                        s(&work.join("out")),
                    ];
                    a.extend(
                        short_run(toml_mode(&plant.2), &[])
                            .into_iter()
                            .map(OsString::from),
                    );
                    a
                }
            }
        }
        Target::Description => {
            let mut entries = plant.1.clone();
            for e in &mut entries {
                if let ZipEntry::File(n, bytes) = e
                    && n == "modelDescription.xml"
                {
                    mutate_description(rng, bytes);
                }
            }
            let fmu = input.join("case.fmu");
            write_entries(&fmu, &entries);
            if rng.random_bool(0.3) {
                vec![o("info"), s(&fmu)]
            } else {
                let mut a = vec![
                    o("simulate"),
                    s(&fmu),
                    o("--max-rows"),
                    o("20000"),
                    o("--output-file"),
                    s(&work.join("out.csv")),
                ];
                if rng.random_bool(0.5) {
                    a.extend([o("--stop-time"), o("0.5")]);
                }
                a
            }
        }
        Target::Config => {
            let fmu = input.join(format!("{}.fmu", plant.0));
            write_entries(&fmu, &plant.1);
            let mut toml = plant.2.clone();
            let mutated = mutate_config(rng, &mut toml, extreme);
            let config = input.join("case.toml");
            std::fs::write(&config, &toml).expect("the case");
            let mut a = vec![
                o("--fmu"),
                s(&fmu),
                o("--config"),
                s(&config),
                o("--quiet"),
                o("--out"),
                s(&work.join("out")),
            ];
            a.extend(
                short_run(toml_mode(&toml), &mutated)
                    .into_iter()
                    .map(OsString::from),
            );
            a
        }
        Target::Flags => {
            let fmu = input.join(format!("{}.fmu", plant.0));
            write_entries(&fmu, &plant.1);
            std::fs::write(input.join(format!("{}.toml", plant.0)), &plant.2).expect("the case");
            if rng.random_bool(0.4) {
                simulate_flags(rng, &fmu, &input, &work)
            } else {
                main_flags(rng, &fmu, &work, extreme)
            }
        }
        _ => unreachable!("the corpus of the later targets is loaded when they run"),
    }
}

fn mutate_archive(rng: &mut ChaCha8Rng, entries: &mut Vec<ZipEntry>) {
    for _ in 0..rng.random_range(1..4) {
        let i = rng
            .random_range(0..entries.len().max(1))
            .min(entries.len().saturating_sub(1));
        match rng.random_range(0..12) {
            0 => {
                if !entries.is_empty() {
                    entries.remove(i);
                }
            }
            1 => {
                if let Some(e) = entries.get(i).cloned() {
                    entries.push(e);
                }
            }
            2 | 3 => {
                let name = *[
                    "../x.txt",
                    "../../x.txt",
                    "/tmp/qimpc-fuzz-escape.txt",
                    "resources/../../x.txt",
                    "..\\x.txt",
                    "C:\\x.txt",
                    "./modelDescription.xml",
                    "modelDescription.xml/",
                    "binaries",
                    "binaries/linux64",
                    "a\u{0}b",
                    "",
                    "/",
                    "resources//x",
                ]
                .choose(rng)
                .unwrap();
                entries.push(ZipEntry::File(name.to_string(), b"x".to_vec()));
            }
            4 | 5 => {
                let name = *[
                    "l",
                    "resources",
                    "m",
                    "modelDescription.xml",
                    "binaries/linux64/l.so",
                ]
                .choose(rng)
                .unwrap();
                let target = *[
                    ".",
                    "..",
                    "/",
                    "/dev/zero",
                    "l/../l/../..",
                    "/etc/passwd",
                    "l",
                ]
                .choose(rng)
                .unwrap();
                entries.insert(0, ZipEntry::Link(name.into(), target.into()));
                if rng.random_bool(0.5) {
                    entries.push(ZipEntry::File(
                        format!("./{name}/escaped.txt"),
                        b"x".to_vec(),
                    ));
                }
            }
            6 => {
                // A file where a folder is needed, and the other way round.
                entries.insert(0, ZipEntry::File("binaries/linux64".into(), b"x".to_vec()));
            }
            7 => entries.insert(0, ZipEntry::Dir("modelDescription.xml/".into())),
            8 => {
                for k in 0..rng.random_range(100..3000) {
                    entries.push(ZipEntry::File(format!("resources/f{k}"), vec![]));
                }
            }
            9 => {
                if let Some(ZipEntry::File(n, _)) = entries.get_mut(i) {
                    let new = hostile_text(rng);
                    *n = if rng.random_bool(0.5) {
                        new
                    } else {
                        format!("{n}{new}")
                    };
                }
            }
            10 => {
                if let Some(ZipEntry::File(n, b)) = entries.get_mut(i)
                    && n == "modelDescription.xml"
                {
                    mutate_description(rng, b);
                }
            }
            _ => entries.push(ZipEntry::Dir("resources/d/".into())),
        }
    }
}

fn simulate_flags(rng: &mut ChaCha8Rng, fmu: &Path, input: &Path, work: &Path) -> Vec<OsString> {
    let mut a: Vec<String> = vec!["simulate".into(), fmu.display().to_string()];
    let num = |rng: &mut ChaCha8Rng| NUMBERS.choose(rng).unwrap().to_string();
    let mut used = [false; 8];
    for _ in 0..rng.random_range(1..5) {
        let k = rng.random_range(0..8usize);
        if std::mem::replace(&mut used[k.min(6)], true) {
            continue;
        }
        match k {
            0 => a.push(format!("--start-time={}", num(rng))),
            1 => a.push(format!("--stop-time={}", num(rng))),
            2 => a.push(format!("--step={}", num(rng))),
            3 => a.push(format!("--relative-tolerance={}", num(rng))),
            4 => {
                a.push("--start-values".into());
                let name = *["dt", "method", "k", "T_out", "x_start", "x", "bogus", ""]
                    .choose(rng)
                    .unwrap();
                a.push(format!("{name}={}", hostile_text(rng)));
            }
            5 => {
                a.push("--output-variables".into());
                a.push(hostile_text(rng));
            }
            6 => {
                let csv = input.join("input.csv");
                std::fs::write(&csv, hostile_csv(rng)).expect("the case");
                a.push("--input-file".into());
                a.push(csv.display().to_string());
            }
            _ => {
                a.push("--input-file".into());
                a.push(
                    (*["/dev/zero", "/dev/null", "/", "missing.csv"]
                        .choose(rng)
                        .unwrap())
                    .into(),
                );
            }
        }
    }
    a.extend([
        "--max-rows".into(),
        "20000".into(),
        "--output-file".into(),
        work.join("out.csv").display().to_string(),
    ]);
    a.into_iter().map(OsString::from).collect()
}

fn hostile_csv(rng: &mut ChaCha8Rng) -> String {
    let names = ["u", "P1", "T_out", "a", "F", "time", "", "\"x"];
    let cols = rng.random_range(0..4);
    let mut s = String::from("\"time\"");
    for _ in 0..cols {
        s.push_str(&format!(",\"{}\"", names.choose(rng).unwrap()));
    }
    s.push('\n');
    for r in 0..rng.random_range(0..50) {
        let t = if rng.random_bool(0.8) {
            format!("{}", r as f64 * 0.1)
        } else {
            num_text(rng)
        };
        s.push_str(&t);
        for _ in 0..cols + usize::from(rng.random_bool(0.05)) {
            s.push(',');
            s.push_str(&if rng.random_bool(0.7) {
                format!("{}", rng.random_range(-10.0..10.0))
            } else {
                num_text(rng)
            });
        }
        s.push('\n');
    }
    s
}

fn num_text(rng: &mut ChaCha8Rng) -> String {
    NUMBERS.choose(rng).unwrap().to_string()
}

fn main_flags(rng: &mut ChaCha8Rng, fmu: &Path, work: &Path, extreme: bool) -> Vec<OsString> {
    let mode = *["online", "receding", "classical"].choose(rng).unwrap();
    let mut a: Vec<String> = vec![
        "--fmu".into(),
        fmu.display().to_string(),
        "--mode".into(),
        mode.into(),
        "--quiet".into(),
        "--out".into(),
        work.join("out").display().to_string(),
    ];
    let mut mutated = vec![];
    let size = |rng: &mut ChaCha8Rng| -> String {
        if extreme && rng.random_bool(0.5) {
            HUGE_SIZES.choose(rng).unwrap().to_string()
        } else {
            SMALL_SIZES.choose(rng).unwrap().to_string()
        }
    };
    let real = |rng: &mut ChaCha8Rng| -> String {
        (*[
            "NaN", "inf", "-inf", "1e308", "1e309", "-1", "0", "0.5", "1e-3", "x", "",
        ]
        .choose(rng)
        .unwrap())
        .to_string()
    };
    let mut used = [false; 14];
    for _ in 0..rng.random_range(1..4) {
        let k = rng.random_range(0..14usize);
        if std::mem::replace(&mut used[k], true) {
            continue;
        }
        match k {
            k @ 0..=6 => {
                let (flag, key) = [
                    ("--horizon", "horizon"),
                    ("--iterations", "iterations"),
                    ("--warmup", "warmup_iterations"),
                    ("--layers", "layers"),
                    ("--qubits", "qubits"),
                    ("--seeds", "seeds"),
                    ("--shots", "shots"),
                ][k];
                a.push(format!("{flag}={}", size(rng)));
                mutated.push(key.to_string());
            }
            7 => {
                a.push(format!("--lr={}", real(rng)));
            }
            8 => {
                // Small epsilons only make long runs (Hoeffding: 1e-3 and
                // 1e-3 give 3.8 million shots): extreme profile only.
                let eps = if extreme && rng.random_bool(0.5) {
                    (*["1e-9", "1e-3"].choose(rng).unwrap()).to_string()
                } else {
                    (*["NaN", "inf", "-1", "0", "0.5", "0.2", "x", ""]
                        .choose(rng)
                        .unwrap())
                    .to_string()
                };
                a.push(format!("--epsilon={eps}"));
                a.push(format!("--delta={}", real(rng)));
                mutated.push("epsilon".into());
            }
            9 => a.push(format!(
                "--target={}={}",
                ["T1", "x", "theta", "bogus", ""].choose(rng).unwrap(),
                real(rng)
            )),
            10 => a.push(format!(
                "--param={}={}",
                ["method", "dt", "k", "T_out", "bogus", "x_start"]
                    .choose(rng)
                    .unwrap(),
                hostile_text(rng)
            )),
            11 => a.push(format!(
                "--{}={}",
                ["controls", "states"].choose(rng).unwrap(),
                ["P1", "x", "bogus", "", "P1,P1", "T1"].choose(rng).unwrap()
            )),
            12 => a.push(format!(
                "--{}={}",
                ["map", "optimizer"].choose(rng).unwrap(),
                ["clip", "scale", "adam", "sgd", "spsa", "bogus", "online"]
                    .choose(rng)
                    .unwrap()
            )),
            _ => a.push(format!(
                "--{}={}",
                ["config", "model"].choose(rng).unwrap(),
                ["/dev/null", "/", "missing.toml", fmu.to_str().unwrap_or("")]
                    .choose(rng)
                    .unwrap()
            )),
        }
    }
    a.extend(short_run(mode, &mutated));
    a.into_iter().map(OsString::from).collect()
}

/// Runs `cosim args` in `dir` under the timeout and the memory limit.
fn run_case(
    cosim: &Path,
    args: &[OsString],
    dir: &Path,
    timeout: Duration,
) -> (Outcome, u64, String) {
    use std::os::unix::process::{CommandExt, ExitStatusExt};
    let stderr_path = dir.join("stderr.txt");
    let stderr = std::fs::File::create(&stderr_path).expect("the case's stderr");
    let mut cmd = Command::new(cosim);
    cmd.args(args)
        .current_dir(dir.join("work"))
        .env("TMPDIR", dir.join("tmp"))
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr);
    // SAFETY: runs in the forked child before exec; setrlimit is
    // async-signal-safe and touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            let limit = libc::rlimit {
                rlim_cur: AS_LIMIT,
                rlim_max: AS_LIMIT,
            };
            libc::setrlimit(libc::RLIMIT_AS, &limit);
            let none = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            libc::setrlimit(libc::RLIMIT_CORE, &none);
            Ok(())
        });
    }
    let child = cmd.spawn().expect("starting qimpc-cosim");
    let pid = child.id() as libc::pid_t;
    let start = Instant::now();
    let mut status: libc::c_int = 0;
    // SAFETY: a zeroed rusage is a valid value of the plain C struct.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let mut timed_out = false;
    loop {
        // SAFETY: `pid` is our child, not yet reaped; both out-pointers are
        // valid for the call.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break;
        }
        if r < 0 {
            panic!("wait4: {}", std::io::Error::last_os_error());
        }
        if start.elapsed() > timeout && !timed_out {
            timed_out = true;
            // SAFETY: signals our own child, which has not been reaped.
            unsafe { libc::kill(pid, libc::SIGKILL) };
        }
        std::thread::sleep(Duration::from_millis(
            if start.elapsed() < Duration::from_millis(200) {
                2
            } else {
                20
            },
        ));
    }
    // `child` was reaped by wait4; dropping it does not wait again.
    drop(child);
    let rss = usage.ru_maxrss.max(0) as u64;
    let text = std::fs::read(&stderr_path).unwrap_or_default();
    let text = String::from_utf8_lossy(&text);
    let tail: String = {
        let t = text.trim_end();
        let start = t.len().saturating_sub(1500);
        let start = (start..t.len())
            .find(|&i| t.is_char_boundary(i))
            .unwrap_or(t.len());
        t[start..].to_string()
    };
    let st = std::process::ExitStatus::from_raw(status);
    let outcome = if timed_out {
        Outcome::Timeout
    } else if let Some(sig) = st.signal() {
        Outcome::Signal(sig)
    } else {
        match st.code() {
            Some(0) => Outcome::Accepted,
            Some(101) => Outcome::Panic,
            _ if text.contains("panicked at") => Outcome::Panic,
            Some(1 | 2) if text.contains("error: ") => Outcome::CleanError,
            Some(c) => Outcome::Unexpected(c),
            None => Outcome::Unexpected(-1),
        }
    };
    (outcome, rss, tail)
}

/// Anything in `dir` outside `work/`, `tmp/`, `in/` and the stderr file.
fn escaped(dir: &Path) -> Option<String> {
    let mut extra = vec![];
    for e in std::fs::read_dir(dir).ok()?.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !["work", "tmp", "in", "stderr.txt"].contains(&name.as_str()) {
            extra.push(name);
        }
    }
    if Path::new("/tmp/qimpc-fuzz-escape.txt").exists() {
        extra.push("/tmp/qimpc-fuzz-escape.txt".into());
    }
    (!extra.is_empty()).then(|| extra.join(", "))
}

fn case_rng(seed: u64, target: Target, case: usize) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(
        seed ^ target.salt().rotate_left(32) ^ (case as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
    )
}

fn load_corpus(options: &Options) -> Corpus {
    let dir = crate::fmus();
    let plants = crate::PLANTS
        .iter()
        .map(|id| {
            let entries = read_entries(&dir.join(format!("{id}.fmu")));
            let toml = std::fs::read_to_string(dir.join(format!("{id}.toml"))).expect("the TOML");
            (id.to_string(), entries, toml)
        })
        .collect();
    let foreign = vec![
        ZipEntry::File(
            "modelDescription.xml".into(),
            include_bytes!("../fixtures/foreign_fmu/modelDescription.xml").to_vec(),
        ),
        ZipEntry::Dir("binaries/".into()),
        ZipEntry::Dir("binaries/linux64/".into()),
        ZipEntry::File(
            "binaries/linux64/foreign_tank.so".into(),
            std::fs::read(env!("FOREIGN_TANK_SO")).expect("the foreign fixture"),
        ),
        ZipEntry::File("resources/readme.txt".into(), b"resources".to_vec()),
    ];
    let more = options
        .targets
        .iter()
        .any(|t| t.needs_more())
        .then(|| more::load(&options.cosim, &options.scratch.join("corpus")));
    Corpus {
        plants,
        foreign,
        more,
    }
}

/// Runs the harness.
pub fn run(options: &Options) -> Report {
    std::fs::create_dir_all(&options.scratch).expect("the scratch folder");
    let corpus = load_corpus(options);
    let report = Mutex::new(Report {
        counts: options
            .targets
            .iter()
            .map(|&t| (t, Counts::default()))
            .collect(),
        bad: vec![],
    });
    let next = AtomicUsize::new(0);
    let n_targets = options.targets.len();
    std::thread::scope(|scope| {
        for _ in 0..options.jobs.max(1) {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let (ti, case) = (k % n_targets, k / n_targets);
                    match options.budget {
                        Budget::Cases(n) if case >= n => break,
                        Budget::Until(t) if Instant::now() >= t => break,
                        _ => {}
                    }
                    let target = options.targets[ti];
                    let dir = options.scratch.join(format!("{}-{case}", target.name()));
                    let _ = std::fs::remove_dir_all(&dir);
                    for d in ["work", "tmp", "in"] {
                        std::fs::create_dir_all(dir.join(d)).expect("the case folder");
                    }
                    let mut rng = case_rng(options.seed, target, case);
                    let args = build_case(target, &mut rng, &corpus, &dir, options.extreme_sizes);
                    let (mut outcome, rss, stderr) =
                        run_case(&options.cosim, &args, &dir, options.timeout);
                    if let Some(e) = escaped(&dir) {
                        outcome = Outcome::Escape(e);
                    }
                    let over = rss > RSS_LIMIT_KIB;
                    if options.verbose {
                        let last = stderr
                            .lines()
                            .find(|l| l.starts_with("error"))
                            .unwrap_or("");
                        eprintln!("{} {case}: {outcome:?} {} KiB: {last}", target.name(), rss);
                    }
                    let mut r = report.lock().unwrap_or_else(|e| e.into_inner());
                    let c = &mut r.counts[ti].1;
                    c.cases += 1;
                    c.peak_rss_kib = c.peak_rss_kib.max(rss);
                    c.over_rss += usize::from(over);
                    match outcome {
                        Outcome::CleanError => c.clean_errors += 1,
                        Outcome::Accepted => c.accepted += 1,
                        Outcome::Panic => c.panics += 1,
                        Outcome::Signal(_) => c.signals += 1,
                        Outcome::Timeout => c.timeouts += 1,
                        Outcome::Escape(_) | Outcome::Unexpected(_) => c.other += 1,
                    }
                    if outcome.is_bad() || over {
                        let kept = options.failures.join(format!(
                            "{}-seed{}-case{case}",
                            target.name(),
                            options.seed
                        ));
                        let _ = std::fs::remove_dir_all(&kept);
                        let _ = std::fs::create_dir_all(&kept);
                        let _ = copy_dir(&dir.join("in"), &kept);
                        let args: Vec<String> = args
                            .iter()
                            .map(|a| a.to_string_lossy().into_owned())
                            .collect();
                        let _ = std::fs::write(kept.join("args.txt"), args.join("\n"));
                        let _ = std::fs::write(kept.join("stderr.txt"), &stderr);
                        r.bad.push(Bad {
                            target,
                            case,
                            outcome,
                            rss_kib: rss,
                            args,
                            stderr,
                            kept,
                        });
                    }
                    drop(r);
                    if !options.verbose {
                        let _ = std::fs::remove_dir_all(&dir);
                    }
                }
            });
        }
    });
    let mut r = report.into_inner().unwrap_or_else(|e| e.into_inner());
    r.bad.sort_by_key(|b| (b.target.name(), b.case));
    r
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    for e in std::fs::read_dir(from)? {
        let e = e?;
        if e.file_type()?.is_file() {
            std::fs::copy(e.path(), to.join(e.file_name()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_values_are_found_with_their_keys() {
        let t = "id = \"room\"\n[policy]\nqubits = 6\noffset = [22.0, 22.0]\np = { a = 1, b = [1, 2] }\n";
        let keys: Vec<(String, String)> = toml_values(t)
            .into_iter()
            .map(|(k, a, b)| (k, t[a..b].to_string()))
            .collect();
        assert_eq!(toml_values("é = 1\n§x = 2").len(), 2);
        assert_eq!(
            keys,
            [
                ("id".into(), "\"room\"".into()),
                ("qubits".into(), "6".into()),
                ("offset".into(), "[22.0, 22.0]".into()),
                ("p".into(), "{ a = 1, b = [1, 2] }".into()),
                ("a".into(), "1".into()),
                ("b".into(), "[1, 2]".into()),
            ]
        );
    }

    #[test]
    fn cases_are_reproducible_from_the_seed() {
        let a: u64 = case_rng(7, Target::Config, 3).random();
        let b: u64 = case_rng(7, Target::Config, 3).random();
        let c: u64 = case_rng(7, Target::Config, 4).random();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
