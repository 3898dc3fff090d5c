//! The `building24` FMU: 24 zones (plants.md §6).
fmu::export_fmu!(building::Building<24>);
