//! What the controller benches share: an instance of the controller in a
//! resources folder, instantiated and initialised through the entry
//! points' bodies as a master does it.

use std::ffi::CString;
use std::path::Path;

use fmu::abi::*;
use fmu::export::slave as e;
use qimpc_controller::Controller;

/// The controller in `resources` (a folder with its spec and policy),
/// instantiated under its own GUID and through initialisation.
pub fn initialised(resources: &Path) -> fmi2Component {
    let (_, guid) = e::slave_description::<Controller>(resources).unwrap();
    let callbacks = fmi2CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let name = CString::new("bench").unwrap();
    let guid = CString::new(guid).unwrap();
    let uri = CString::new(format!("file://{}", resources.display())).unwrap();
    // SAFETY: valid strings and callbacks, as a host passes them (the
    // instance copies what it keeps).
    let comp = unsafe {
        e::instantiate::<Controller>(
            name.as_ptr(),
            fmi2Type::fmi2CoSimulation as i32,
            guid.as_ptr(),
            uri.as_ptr(),
            &callbacks,
            FMI2_FALSE,
            FMI2_FALSE,
        )
    };
    assert!(!comp.is_null());
    // SAFETY: a live instance; the calls of a master.
    unsafe {
        assert_eq!(
            e::setup_experiment::<Controller>(comp, 0, 0.0, 0.0, 0, 0.0),
            fmi2Status::fmi2OK
        );
        assert_eq!(
            e::enter_initialization_mode::<Controller>(comp),
            fmi2Status::fmi2OK
        );
        assert_eq!(
            e::exit_initialization_mode::<Controller>(comp),
            fmi2Status::fmi2OK
        );
    }
    comp
}
