//! FMI 3.0 value access: Float64 and Int32 by value reference, and the
//! other types refused by name.

use super::*;

/// Checks `nValues == nvr` (all variables are scalars).
fn scalars(function: &str, nvr: usize, n_values: usize) -> Result<(), String> {
    if nvr == n_values {
        Ok(())
    } else {
        Err(format!(
            "{function}: nValues = {n_values} for {nvr} scalar variables"
        ))
    }
}

/// Runs `body` with the checked value references of a getter or setter of
/// scalars (`nValues == nvr`).
///
/// # Safety
/// `c` is any pointer; `vr` valid for `nvr`.
unsafe fn with_refs<P: Plant>(
    c: fmi3Instance,
    function: &str,
    allowed: &[Mode],
    (vr, nvr, n_values): (*const fmi3ValueReference, usize, usize),
    body: impl FnOnce(&mut Instance, &[u32]) -> Result<(), String>,
) -> fmi3Status {
    // SAFETY: see `with3`; the slice is checked for null and length.
    unsafe {
        with3::<P>(c, function, allowed, |inst| {
            scalars(function, nvr, n_values)?;
            body(inst, slice(vr, nvr, "vr")?)?;
            Ok(OK)
        })
    }
}

/// `fmi3GetFloat64` (`time` included).
///
/// # Safety
/// `vr` valid for `nvr`, `values` for `n_values`.
pub unsafe fn fmi3_get_float64<P: Plant>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    let refs = (vr, nvr, n_values);
    // SAFETY: see `with_refs`; the slice is checked for null and length.
    unsafe {
        with_refs::<P>(c, "fmi3GetFloat64", READABLE, refs, |inst, vrs| {
            let out = slice_mut(values, n_values, "values")?;
            let t = time_vr::<P>();
            let nx = inst.desc.nx as u32;
            let mut dx = vec![];
            for (o, &r) in out.iter_mut().zip(vrs) {
                if r == t {
                    *o = inst.data.time;
                } else if r > t && r - t <= nx {
                    if dx.is_empty() {
                        dx = vec![0.0; nx as usize];
                        inst.derivatives::<P>(&mut dx);
                    }
                    *o = dx[(r - t - 1) as usize];
                } else {
                    let mut one = [0.0];
                    inst.get_real(&[r], &mut one)?;
                    *o = one[0];
                }
            }
            Ok(())
        })
    }
}

/// `fmi3SetFloat64` (`time` cannot be set).
///
/// # Safety
/// `vr` valid for `nvr`, `values` for `n_values`.
pub unsafe fn fmi3_set_float64<P: Plant>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    let refs = (vr, nvr, n_values);
    // SAFETY: see `with_refs`; the slice is checked for null and length.
    unsafe {
        with_refs::<P>(c, "fmi3SetFloat64", WRITABLE, refs, |inst, vrs| {
            let vals = slice(values, n_values, "values")?;
            let t = time_vr::<P>();
            if let Some(r) = vrs
                .iter()
                .find(|&&r| r >= t && r <= t + inst.desc.nx as u32)
            {
                return Err(format!(
                    "value reference {r} is `time` or a derivative: it cannot be set"
                ));
            }
            inst.set_real(vrs, vals)
        })
    }
}

/// `fmi3GetInt32` (the `method` parameter).
///
/// # Safety
/// `vr` valid for `nvr`, `values` for `n_values`.
pub unsafe fn fmi3_get_int32<P: Plant>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Int32,
    n_values: usize,
) -> fmi3Status {
    let refs = (vr, nvr, n_values);
    // SAFETY: see `with_refs`; the slice is checked for null and length.
    unsafe {
        with_refs::<P>(c, "fmi3GetInt32", READABLE, refs, |inst, vrs| {
            inst.get_integer(vrs, slice_mut(values, n_values, "values")?)
        })
    }
}

/// `fmi3SetInt32` (the `method` parameter).
///
/// # Safety
/// `vr` valid for `nvr`, `values` for `n_values`.
pub unsafe fn fmi3_set_int32<P: Plant>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Int32,
    n_values: usize,
) -> fmi3Status {
    let refs = (vr, nvr, n_values);
    // SAFETY: see `with_refs`; the slice is checked for null and length.
    unsafe {
        with_refs::<P>(c, "fmi3SetInt32", WRITABLE, refs, |inst, vrs| {
            inst.set_integer(vrs, slice(values, n_values, "values")?)
        })
    }
}

/// A getter or setter of a type the FMU has no variable of: fine for no
/// references, an error naming the reference otherwise.
///
/// # Safety
/// `vr` valid for `nvr`.
pub unsafe fn fmi3_no_variables<P: Plant>(
    c: fmi3Instance,
    function: &str,
    vr: *const fmi3ValueReference,
    nvr: usize,
) -> fmi3Status {
    // SAFETY: see `with3`.
    unsafe {
        with3::<P>(c, function, ANY, |_| {
            let vrs = slice(vr, nvr, "vr")?;
            match vrs.first() {
                None => Ok(OK),
                Some(r) => Err(format!(
                    "value reference {r}: the FMU has no variable of this type"
                )),
            }
        })
    }
}

/// A function this FMU does not provide: `fmi3Error` and a log line.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub unsafe fn fmi3_unsupported<P: Plant>(c: fmi3Instance, function: &str) -> fmi3Status {
    // SAFETY: see `with3`.
    unsafe {
        with3::<P>(c, function, ANY, |_| {
            Err(format!(
                "not provided: {} is a Co-Simulation FMU without event mode, clocks or derivatives",
                description::<P>().id
            ))
        })
    }
}
