//! The `building8` FMU: 8 zones (plants.md §6).
fmu::export_fmu!(building::Building<8>);
