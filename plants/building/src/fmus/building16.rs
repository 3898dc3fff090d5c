//! The `building16` FMU: 16 zones (plants.md §6).
fmu::export_fmu!(building::Building<16>);
