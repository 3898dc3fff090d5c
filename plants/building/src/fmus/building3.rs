//! The `building3` FMU: 3 zones (plants.md §6).
fmu::export_fmu!(building::Building<3>);
