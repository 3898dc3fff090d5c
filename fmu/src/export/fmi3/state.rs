//! FMI 3.0 FMU states: get, set, free, serialize and deserialize.

use super::*;

/// `fmi3GetFMUState`.
///
/// # Safety
/// `state` null or valid.
pub unsafe fn fmi3_get_fmu_state<P: Plant>(
    c: fmi3Instance,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: the FMI 2.0 body validates the pointers; the states are the same.
    status3(unsafe {
        crate::export::fmi2_get_fmu_state::<PlantFmu<P>>(
            c as fmi2Component,
            state as *mut fmi2FMUstate,
        )
    })
}

/// `fmi3SetFMUState`.
///
/// # Safety
/// `state` any pointer; used only if this instance made it.
pub unsafe fn fmi3_set_fmu_state<P: Plant>(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
    // SAFETY: as above.
    status3(unsafe {
        crate::export::fmi2_set_fmu_state::<PlantFmu<P>>(c as fmi2Component, state as fmi2FMUstate)
    })
}

/// `fmi3FreeFMUState`.
///
/// # Safety
/// `state` null or valid.
pub unsafe fn fmi3_free_fmu_state<P: Plant>(
    c: fmi3Instance,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: as above.
    status3(unsafe {
        crate::export::fmi2_free_fmu_state::<PlantFmu<P>>(
            c as fmi2Component,
            state as *mut fmi2FMUstate,
        )
    })
}

/// `fmi3SerializedFMUStateSize`.
///
/// # Safety
/// `size` null or valid.
pub unsafe fn fmi3_serialized_fmu_state_size<P: Plant>(
    c: fmi3Instance,
    state: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    // SAFETY: as above.
    status3(unsafe {
        crate::export::fmi2_serialized_fmu_state_size::<PlantFmu<P>>(
            c as fmi2Component,
            state as fmi2FMUstate,
            size,
        )
    })
}

/// `fmi3SerializeFMUState`.
///
/// # Safety
/// `bytes` valid for `size`.
pub unsafe fn fmi3_serialize_fmu_state<P: Plant>(
    c: fmi3Instance,
    state: fmi3FMUState,
    bytes: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    // SAFETY: as above.
    status3(unsafe {
        crate::export::fmi2_serialize_fmu_state::<PlantFmu<P>>(
            c as fmi2Component,
            state as fmi2FMUstate,
            bytes as *mut crate::abi::fmi2Byte,
            size,
        )
    })
}

/// `fmi3DeserializeFMUState`.
///
/// # Safety
/// `bytes` valid for `size`; `state` null or valid.
pub unsafe fn fmi3_deserialize_fmu_state<P: Plant>(
    c: fmi3Instance,
    bytes: *const fmi3Byte,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: as above.
    status3(unsafe {
        crate::export::fmi2_de_serialize_fmu_state::<PlantFmu<P>>(
            c as fmi2Component,
            bytes as *const crate::abi::fmi2Byte,
            size,
            state as *mut fmi2FMUstate,
        )
    })
}
