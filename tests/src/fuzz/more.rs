//! The harness's targets for the surfaces added after the first four:
//!
//! - [`Target::Controller`]: a room controller FMU of either kind, one of
//!   its resources mutated (`policy.json`, `controller.json`, and for the
//!   receding kind `experiment.toml` and the prediction model `model.fmu`,
//!   an archive in the archive); run through `info` and `simulate`;
//! - [`Target::Ssp`]: the room's closed loop as an SSP archive, its
//!   `SystemStructure.ssd` (attribute values, lines, nesting, a DTD,
//!   components repeated onto one source) or its entries mutated; run
//!   through `cosim` (either scheme);
//! - [`Target::Policy`]: a trained `policy.json` mutated (numbers, names,
//!   lines); run through `evaluate`, the main job's `--init-policy` and
//!   `export-controller`;
//! - [`Target::Fmi3`]: the FMI 3.0 plants' `modelDescription.xml` mutated
//!   as [`Target::Description`] mutates the FMI 2.0 ones; run through
//!   `info` and `simulate`.
//!
//! The corpus is made once per harness run by the binary under test
//! (`--mode online` for 2 steps, `export-controller` of both kinds,
//! `export-system`).

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;

use rand::Rng;
use rand::seq::IndexedRandom;
use rand_chacha::ChaCha8Rng;

use super::{
    NAMES, NUMBERS, Target, ZipEntry, hostile_text, mutate_archive, mutate_config,
    mutate_description, mutate_lines, read_entries, write_entries,
};

/// The inputs of the four targets.
pub(super) struct Corpus {
    /// The policy kind controller's entries.
    policy_ctrl: Vec<ZipEntry>,
    /// The receding kind controller's entries.
    receding_ctrl: Vec<ZipEntry>,
    /// The loop archive's entries.
    ssp: Vec<ZipEntry>,
    /// The trained policy's text.
    policy: Vec<u8>,
    /// The room plant FMU (built).
    room: PathBuf,
    /// The controller library.
    library: PathBuf,
    /// The FMI 3.0 plants' entries.
    fmi3: Vec<Vec<ZipEntry>>,
}

fn make(cosim: &Path, args: &[&str]) {
    let out = Command::new(cosim)
        .args(args)
        .output()
        .expect("running qimpc-cosim");
    assert!(
        out.status.success(),
        "making the fuzz corpus: qimpc-cosim {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Makes the corpus in `dir` with the binary `cosim`.
pub(super) fn load(cosim: &Path, dir: &Path) -> Corpus {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).expect("the corpus folder");
    let s = |p: &Path| p.to_str().expect("UTF-8 paths").to_string();
    let room = crate::fmu_file("room");
    let library = crate::controller_library();
    let train = dir.join("train");
    make(
        cosim,
        &[
            "--fmu",
            &s(&room),
            "--mode",
            "online",
            "--seeds",
            "1",
            "--steps",
            "2",
            "--quiet",
            "--out",
            &s(&train),
        ],
    );
    let policy = train.join("policy.json");
    let toml = std::fs::read_to_string(crate::workspace_root().join("models/room.toml"))
        .expect("models/room.toml");
    let head = &toml[..toml.find("[receding]").expect("a [receding] table")];
    let cfg = dir.join("room.toml");
    std::fs::write(
        &cfg,
        format!("{head}[receding]\nhorizon = 2\niterations = 1\nwarmup_iterations = 1\n"),
    )
    .expect("the corpus config");
    let mut ctrl = Vec::new();
    for kind in ["policy", "receding"] {
        let out = dir.join(format!("room_{kind}.fmu"));
        let mut args = vec![
            "export-controller".to_string(),
            "--kind".into(),
            kind.into(),
            "--policy".into(),
            s(&policy),
            "--plant".into(),
            s(&room),
            "--library".into(),
            s(&library),
            "-o".into(),
            s(&out),
        ];
        if kind == "receding" {
            args.extend(["--config".into(), s(&cfg)]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        make(cosim, &args);
        ctrl.push(out);
    }
    let ssp = dir.join("room_loop.ssp");
    make(
        cosim,
        &[
            "export-system",
            "--plant",
            &s(&room),
            "--controller",
            &s(&ctrl[0]),
            "-o",
            &s(&ssp),
        ],
    );
    let fmi3 = ["room", "tracking"]
        .iter()
        .map(|id| read_entries(&crate::fmus3().join(format!("{id}.fmu"))))
        .collect();
    Corpus {
        policy_ctrl: read_entries(&ctrl[0]),
        receding_ctrl: read_entries(&ctrl[1]),
        ssp: read_entries(&ssp),
        policy: std::fs::read(&policy).expect("the policy"),
        room,
        library,
        fmi3,
    }
}

/// JSON mutations: a number or a string value replaced by a hostile one,
/// or the line mutations.
fn mutate_json(rng: &mut ChaCha8Rng, text: &mut Vec<u8>) {
    for _ in 0..rng.random_range(1..4) {
        let spans = value_spans(text);
        match rng.random_range(0..10) {
            0..=5 if !spans.is_empty() => {
                let &(a, b, quoted) = spans.choose(rng).expect("not empty");
                let v = if quoted && rng.random_bool(0.6) {
                    format!("\"{}\"", NAMES.choose(rng).expect("names"))
                } else if rng.random_bool(0.2) {
                    hostile_text(rng)
                } else {
                    NUMBERS.choose(rng).expect("numbers").to_string()
                };
                text.splice(a..b, v.into_bytes());
            }
            6 if !spans.is_empty() => {
                // A number array made huge.
                let &(a, b, _) = spans.choose(rng).expect("not empty");
                let n = *[1000usize, 100_000, 1_000_000].choose(rng).expect("sizes");
                let v = format!("[{}0]", "0.5,".repeat(n));
                text.splice(a..b, v.into_bytes());
            }
            _ => mutate_lines(rng, text),
        }
    }
}

/// The spans of the scalar values after `": "` (and in arrays) of a
/// pretty-printed JSON text; whether each is a string.
fn value_spans(text: &[u8]) -> Vec<(usize, usize, bool)> {
    let mut out = vec![];
    let mut i = 0;
    while i < text.len() {
        let starts = (i >= 2 && &text[i - 2..i] == b": ")
            || (i >= 1 && text[i - 1] == b' ' && i >= 2 && text[i - 2] == b' ');
        if starts
            && text[i] == b'"'
            && let Some(len) = text[i + 1..].iter().position(|&c| c == b'"')
        {
            out.push((i, i + len + 2, true));
            i += len + 2;
            continue;
        }
        if starts && (text[i].is_ascii_digit() || text[i] == b'-') {
            let len = text[i..]
                .iter()
                .position(|c| !(c.is_ascii_alphanumeric() || b"+-.".contains(c)))
                .unwrap_or(text.len() - i);
            out.push((i, i + len, false));
            i += len;
            continue;
        }
        i += 1;
    }
    out
}

/// Mutates the entry `name` of `entries` with `f` (if it is there).
fn mutate_entry(entries: &mut [ZipEntry], name: &str, f: impl FnOnce(&mut Vec<u8>)) {
    for e in entries {
        if let ZipEntry::File(n, bytes) = e
            && n == name
        {
            f(bytes);
            return;
        }
    }
}

/// The arguments of one case of `target` (one of this module's four),
/// its inputs written into `dir/in`.
pub(super) fn build_case(
    target: Target,
    rng: &mut ChaCha8Rng,
    corpus: &Corpus,
    dir: &Path,
    extreme: bool,
) -> Vec<OsString> {
    let input = dir.join("in");
    let work = dir.join("work");
    let s = |p: &Path| p.as_os_str().to_os_string();
    let o = |t: &str| OsString::from(t);
    let simulate = |fmu: &Path, stop: &str| {
        vec![
            o("simulate"),
            s(fmu),
            o("--stop-time"),
            o(stop),
            o("--max-rows"),
            o("20000"),
            o("--output-file"),
            s(&work.join("out.csv")),
        ]
    };
    match target {
        Target::Controller => {
            let receding = rng.random_bool(0.5);
            let mut entries = if receding {
                corpus.receding_ctrl.clone()
            } else {
                corpus.policy_ctrl.clone()
            };
            let files: &[&str] = if receding {
                &[
                    "resources/policy.json",
                    "resources/controller.json",
                    "resources/experiment.toml",
                    "resources/model.fmu",
                ]
            } else {
                &["resources/policy.json", "resources/controller.json"]
            };
            let name = *files.choose(rng).expect("files");
            mutate_entry(&mut entries, name, |bytes| match name {
                "resources/experiment.toml" => {
                    let mut t = String::from_utf8_lossy(bytes).into_owned();
                    mutate_config(rng, &mut t, extreme);
                    *bytes = t.into_bytes();
                }
                "resources/model.fmu" => {
                    let inner = input.join("model.fmu");
                    std::fs::write(&inner, &bytes[..]).expect("the case");
                    let mut model = read_entries(&inner);
                    if rng.random_bool(0.5) {
                        mutate_entry(&mut model, "modelDescription.xml", |x| {
                            mutate_description(rng, x)
                        });
                    } else {
                        mutate_archive(rng, &mut model);
                    }
                    write_entries(&inner, &model);
                    *bytes = std::fs::read(&inner).expect("the case");
                }
                _ => mutate_json(rng, bytes),
            });
            let fmu = input.join("ctrl.fmu");
            write_entries(&fmu, &entries);
            if rng.random_bool(0.2) {
                vec![o("info"), s(&fmu)]
            } else {
                simulate(&fmu, "0.3")
            }
        }
        Target::Ssp => {
            let mut entries = corpus.ssp.clone();
            match rng.random_range(0..4) {
                0 => mutate_archive(rng, &mut entries),
                1 => mutate_entry(&mut entries, "SystemStructure.ssd", |x| {
                    // One component repeated many times onto one source.
                    let text = String::from_utf8_lossy(x).into_owned();
                    if let (Some(a), Some(b)) = (
                        text.find("      <ssd:Component name=\"controller\""),
                        text.find("    </ssd:Elements>"),
                    ) && a < b
                    {
                        let block = &text[a..b];
                        let n = *[2usize, 50, 1000].choose(rng).expect("counts");
                        let copies: String = (0..n)
                            .map(|i| {
                                block.replace("name=\"controller\"", &format!("name=\"c{i}\""))
                            })
                            .collect();
                        *x = format!("{}{copies}{}", &text[..b], &text[b..]).into_bytes();
                    }
                }),
                _ => mutate_entry(&mut entries, "SystemStructure.ssd", |x| {
                    mutate_description(rng, x)
                }),
            }
            let ssp = input.join("case.ssp");
            write_entries(&ssp, &entries);
            let scheme = *["jacobi", "feedthrough"].choose(rng).expect("schemes");
            let mut a = vec![o("cosim"), s(&ssp), o("--scheme"), o(scheme)];
            if rng.random_bool(0.7) {
                a.extend([o("--stop-time"), o("0.3")]);
            }
            a.extend([
                o("--max-rows"),
                o("20000"),
                o("--output-file"),
                s(&work.join("out.csv")),
            ]);
            a
        }
        Target::Policy => {
            let mut text = corpus.policy.clone();
            mutate_json(rng, &mut text);
            let policy = input.join("p.json");
            std::fs::write(&policy, &text).expect("the case");
            match rng.random_range(0..3) {
                0 => vec![
                    o("evaluate"),
                    o("--policy"),
                    s(&policy),
                    o("--fmu"),
                    s(&corpus.room),
                    o("--steps"),
                    o("2"),
                    o("--out"),
                    s(&work.join("out")),
                ],
                1 => vec![
                    o("--fmu"),
                    s(&corpus.room),
                    o("--mode"),
                    o("receding"),
                    o("--init-policy"),
                    s(&policy),
                    o("--steps"),
                    o("2"),
                    o("--iterations"),
                    o("1"),
                    o("--warmup"),
                    o("1"),
                    o("--seeds"),
                    o("1"),
                    o("--quiet"),
                    o("--out"),
                    s(&work.join("out")),
                ],
                _ => vec![
                    o("export-controller"),
                    o("--policy"),
                    s(&policy),
                    o("--library"),
                    s(&corpus.library),
                    o("-o"),
                    s(&work.join("c.fmu")),
                ],
            }
        }
        Target::Fmi3 => {
            let mut entries = corpus.fmi3.choose(rng).expect("FMI 3.0 plants").clone();
            mutate_entry(&mut entries, "modelDescription.xml", |x| {
                mutate_description(rng, x)
            });
            let fmu = input.join("case.fmu");
            write_entries(&fmu, &entries);
            if rng.random_bool(0.3) {
                vec![o("info"), s(&fmu)]
            } else {
                simulate(&fmu, "0.5")
            }
        }
        _ => unreachable!("the first four targets are built in `fuzz`"),
    }
}
