//! Shared helpers of the `host_*` tests: package the foreign C FMU (built
//! by `tests/build.rs`) and hostile archives.
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};

/// The foreign FMU's shared library.
pub const FOREIGN_SO: &str = env!("FOREIGN_TANK_SO");
/// The same library without `fmi2CancelStep`.
pub const FOREIGN_NO_CANCEL_SO: &str = env!("FOREIGN_TANK_NO_CANCEL_SO");
/// The same library with a wrong `fmi2GetTypesPlatform`.
pub const FOREIGN_BAD_PLATFORM_SO: &str = env!("FOREIGN_TANK_BAD_PLATFORM_SO");
/// Its hand-written description (VendorAnnotations, tool attributes, ...).
pub const FOREIGN_XML: &str = include_str!("../../fixtures/foreign_fmu/modelDescription.xml");

/// One archive entry.
pub enum Entry {
    /// A file with these bytes.
    File(Vec<u8>),
    /// A symbolic link to this target.
    Link(String),
}

/// Writes a zip archive with these entries.
pub fn write_zip(path: &Path, entries: &[(&str, Entry)]) {
    let file = std::fs::File::create(path).unwrap();
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for (name, entry) in entries {
        match entry {
            Entry::File(bytes) => {
                zip.start_file(*name, opts).unwrap();
                zip.write_all(bytes).unwrap();
            }
            Entry::Link(target) => zip.add_symlink(*name, target, opts).unwrap(),
        }
    }
    zip.finish().unwrap();
}

/// Packages the foreign FMU with description `xml` and library `so` as
/// `dir/<name>.fmu`.
pub fn package_foreign(dir: &Path, name: &str, xml: &str, so: &str) -> PathBuf {
    let path = dir.join(format!("{name}.fmu"));
    write_zip(
        &path,
        &[
            ("modelDescription.xml", Entry::File(xml.as_bytes().to_vec())),
            (
                "binaries/linux64/foreign_tank.so",
                Entry::File(std::fs::read(so).unwrap()),
            ),
            ("resources/readme.txt", Entry::File(b"resources".to_vec())),
        ],
    );
    path
}

/// The foreign FMU as an archive in `dir`.
pub fn foreign_fmu(dir: &Path) -> PathBuf {
    package_foreign(dir, "foreign_tank", FOREIGN_XML, FOREIGN_SO)
}

/// The foreign FMU as an extracted folder in `dir`.
pub fn foreign_folder(dir: &Path) -> PathBuf {
    let root = dir.join("foreign_tank");
    std::fs::create_dir_all(root.join("binaries/linux64")).unwrap();
    std::fs::write(root.join("modelDescription.xml"), FOREIGN_XML).unwrap();
    std::fs::copy(FOREIGN_SO, root.join("binaries/linux64/foreign_tank.so")).unwrap();
    root
}
