//! The packaged FMUs' shared libraries load on glibc 2.17 (manylinux2014):
//! no undefined dynamic symbol is bound to, and no version requirement asks
//! for, a GLIBC version after 2.17. Reads the ELF version tables
//! (`.gnu.version`, `.gnu.version_r`) of every `binaries/*/*.so` inside the
//! archives, built by the step that `cargo xtask fmus` and `cargo xtask
//! example-fmu` ship them with; and the `qimpc-cosim` executable that
//! `cargo xtask install` installs.

// The build-and-package steps of `cargo xtask fmus` / `example-fmu`.
#[allow(dead_code)]
#[path = "../../xtask/src/example_fmu.rs"]
mod example_fmu;
#[allow(dead_code)]
#[path = "../../xtask/src/fmus.rs"]
mod fmus;

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use object::Endianness;
use object::elf;
use object::read::elf::{FileHeader, Sym};
use qimpc_integration::{PLANTS, workspace_root};

/// The newest glibc version a library may need.
const MAX_GLIBC: [u32; 2] = [2, 17];

/// The numbers of a `GLIBC_<n>.<n>...` version name (`GLIBC_2.2.5` gives
/// [2, 2, 5]); `None` for other names (`GLIBC_PRIVATE`, `GCC_3.0`).
fn glibc_numbers(name: &str) -> Option<Vec<u32>> {
    name.strip_prefix("GLIBC_")?
        .split('.')
        .map(|n| n.parse().ok())
        .collect()
}

/// Whether version `name` is a glibc's newer than 2.17 (or `GLIBC_PRIVATE`,
/// which ties a library to one glibc build).
fn too_new(name: &str) -> bool {
    match glibc_numbers(name) {
        Some(v) => v.as_slice() > MAX_GLIBC.as_slice(),
        None => name.starts_with("GLIBC_"),
    }
}

/// What an ELF shared library needs of other libraries' versions.
#[derive(Debug, Default)]
struct Needs {
    /// Undefined dynamic symbols with a version: (symbol, version).
    symbols: Vec<(String, String)>,
    /// The versions of its version requirements (`.gnu.version_r`): what
    /// the loader checks before it binds anything.
    versions: Vec<String>,
}

impl Needs {
    /// The versions newer than 2.17, each with the symbols bound to it
    /// (none when only the requirement names it).
    fn too_new(&self) -> BTreeMap<&str, Vec<&str>> {
        let mut bad: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
        for v in self.versions.iter().filter(|v| too_new(v)) {
            bad.entry(v).or_default();
        }
        for (s, v) in self.symbols.iter().filter(|(_, v)| too_new(v)) {
            bad.entry(v).or_default().push(s);
        }
        bad
    }
}

/// Reads the version needs of the 64-bit ELF shared library `data`.
fn read_needs(data: &[u8]) -> Result<Needs, String> {
    let e = |e: object::read::Error| e.to_string();
    let header = elf::FileHeader64::<Endianness>::parse(data).map_err(e)?;
    let endian = header.endian().map_err(e)?;
    let sections = header.sections(endian, data).map_err(e)?;
    let mut needs = Needs::default();
    let symbols = sections.symbols(endian, data, elf::SHT_DYNSYM).map_err(e)?;
    if let Some(versions) = sections.versions(endian, data).map_err(e)? {
        for (index, sym) in symbols.enumerate() {
            if !sym.is_undefined(endian) {
                continue;
            }
            let at = versions.version_index(endian, index).index();
            if let Some(version) = versions.version(at).map_err(e)? {
                let name = sym.name(endian, symbols.strings()).map_err(e)?;
                needs.symbols.push((
                    String::from_utf8_lossy(name).into_owned(),
                    String::from_utf8_lossy(version.name()).into_owned(),
                ));
            }
        }
    }
    if let Some((mut files, link)) = sections.gnu_verneed(endian, data).map_err(e)? {
        let strings = sections.strings(endian, data, link).map_err(e)?;
        while let Some((_, mut auxs)) = files.next().map_err(e)? {
            while let Some(aux) = auxs.next().map_err(e)? {
                let name = aux.name(endian, strings).map_err(e)?;
                needs
                    .versions
                    .push(String::from_utf8_lossy(name).into_owned());
            }
        }
    }
    Ok(needs)
}

/// Checks every `binaries/*/*.so` of the archive `fmu`; returns one line per
/// library that needs a glibc after 2.17 (naming the versions and the
/// symbols) and the number of libraries read.
fn check_fmu(fmu: &Path) -> (Vec<String>, usize) {
    let file = std::fs::File::open(fmu).unwrap_or_else(|e| panic!("{}: {e}", fmu.display()));
    let mut zip = zip::ZipArchive::new(file).unwrap_or_else(|e| panic!("{}: {e}", fmu.display()));
    let (mut failures, mut libraries) = (Vec::new(), 0);
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).unwrap();
        let name = entry.name().to_string();
        if !(name.starts_with("binaries/") && name.ends_with(".so")) {
            continue;
        }
        let mut data = Vec::new();
        entry.read_to_end(&mut data).unwrap();
        let needs = read_needs(&data).unwrap_or_else(|e| {
            panic!("{} {name}: not a readable ELF library: {e}", fmu.display())
        });
        // Every x86_64 library linked against glibc binds GLIBC_2.2.5, the
        // platform's first version: a reader that finds none reads nothing.
        assert!(
            needs.symbols.iter().any(|(_, v)| v == "GLIBC_2.2.5"),
            "{} {name}: no GLIBC_2.2.5 symbol read: {needs:?}",
            fmu.display()
        );
        let bad = needs.too_new();
        if !bad.is_empty() {
            let what: Vec<String> = bad
                .iter()
                .map(|(v, syms)| {
                    if syms.is_empty() {
                        format!("{v} (required, no symbol)")
                    } else {
                        format!("{v}: {}", syms.join(", "))
                    }
                })
                .collect();
            failures.push(format!(
                "{} {name} needs glibc after 2.17: {}",
                fmu.display(),
                what.join("; ")
            ));
        }
        libraries += 1;
    }
    (failures, libraries)
}

/// The `*.fmu` files of `dir`, sorted.
fn fmus_in(dir: &Path) -> Vec<PathBuf> {
    let mut fmus: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "fmu"))
        .collect();
    fmus.sort();
    fmus
}

#[test]
fn packaged_plant_fmus_need_at_most_glibc_2_17() {
    let fmus = fmus_in(qimpc_integration::fmus());
    for id in PLANTS {
        assert!(
            fmus.iter().any(|f| f.file_stem().is_some_and(|s| s == id)),
            "{id}.fmu was not packaged: {fmus:?}"
        );
    }
    let mut failures = Vec::new();
    for fmu in &fmus {
        let (bad, libraries) = check_fmu(fmu);
        assert!(libraries > 0, "{} holds no binaries/*/*.so", fmu.display());
        failures.extend(bad);
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn example_tank_fmu_needs_at_most_glibc_2_17() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = example_fmu::build(&workspace_root(), &dir.path().join("build"), dir.path())
        .unwrap_or_else(|e| panic!("building examples/tank: {e}"));
    let (failures, libraries) = check_fmu(&fmu);
    assert_eq!(libraries, 1, "tank.fmu holds one library");
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

/// The `qimpc-cosim` that `cargo xtask install` installs (built by the same
/// step, `fmus::build_cosim`) is as portable as the FMU libraries.
#[test]
fn installed_qimpc_cosim_needs_at_most_glibc_2_17() {
    let exe = fmus::build_cosim(&workspace_root())
        .unwrap_or_else(|e| panic!("building the portable qimpc-cosim: {e}"));
    let needs = read_needs(&std::fs::read(&exe).unwrap())
        .unwrap_or_else(|e| panic!("{}: not a readable ELF file: {e}", exe.display()));
    assert!(
        needs.symbols.iter().any(|(_, v)| v == "GLIBC_2.2.5"),
        "{}: no GLIBC_2.2.5 symbol read: {needs:?}",
        exe.display()
    );
    let bad = needs.too_new();
    assert!(
        bad.is_empty(),
        "{} needs glibc after 2.17: {bad:?}",
        exe.display()
    );
    let out = std::process::Command::new(&exe)
        .arg("--version")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}: {out:?}", exe.display());
}

/// The reader finds what the check is for: this test binary is linked by
/// the host's C toolchain, so on a glibc of 2.34 or later it binds
/// `__libc_start_main@GLIBC_2.34`; on an older host nothing it reads may be
/// newer than the host's glibc.
#[test]
fn reader_reports_the_newer_glibc_symbols_of_a_host_linked_binary() {
    // SAFETY: gnu_get_libc_version returns a static NUL-terminated string.
    let host = unsafe { std::ffi::CStr::from_ptr(libc::gnu_get_libc_version()) }
        .to_str()
        .unwrap()
        .to_string();
    let host_numbers = glibc_numbers(&format!("GLIBC_{host}")).unwrap();
    let exe = std::fs::read(std::env::current_exe().unwrap()).unwrap();
    let needs = read_needs(&exe).unwrap();
    let bad = needs.too_new();
    if host_numbers.as_slice() >= [2, 34].as_slice() {
        assert!(
            bad.get("GLIBC_2.34")
                .is_some_and(|s| s.contains(&"__libc_start_main")),
            "glibc {host}: __libc_start_main@GLIBC_2.34 not reported: {bad:?}"
        );
    } else {
        for v in bad.keys() {
            let n = glibc_numbers(v).unwrap_or_default();
            assert!(n <= host_numbers, "glibc {host}: {v} reported: {bad:?}");
        }
    }
}

#[test]
fn versions_compare_in_glibc_order() {
    for ok in [
        "GLIBC_2.2.5",
        "GLIBC_2.3",
        "GLIBC_2.14",
        "GLIBC_2.17",
        "GCC_3.0",
    ] {
        assert!(!too_new(ok), "{ok}");
    }
    for bad in [
        "GLIBC_2.18",
        "GLIBC_2.28",
        "GLIBC_2.34",
        "GLIBC_3.0",
        "GLIBC_PRIVATE",
    ] {
        assert!(too_new(bad), "{bad}");
    }
}
