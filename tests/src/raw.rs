//! Raw FMI 2.0 calls through a plant library's C symbols (libloading), and
//! a logger that records what the FMU says. Deliberately thin: the tests
//! use it to call every function wrongly as well as rightly.
//!
//! The helpers take component pointers as plain values: the FMUs under test
//! look every component up in their registry of live instances before
//! touching it, and probing exactly that is part of the tests.
#![allow(clippy::not_unsafe_ptr_arg_deref)]

use std::collections::HashMap;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::Path;
use std::sync::Mutex;

use fmu::abi::*;

/// One message the FMU logged.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// The instance name it gave.
    pub instance: String,
    /// The status it gave.
    pub status: fmi2Status,
    /// The category.
    pub category: String,
    /// The message, after printf formatting (as a host shows it).
    pub message: String,
}

type Sink = extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

/// A logger environment: pass [`Log::callbacks`] to `fmi2Instantiate`.
/// Keep it boxed (its address is the callbacks' environment).
#[repr(C)]
pub struct Log {
    sink: Sink,
    records: Mutex<Vec<Record>>,
}

unsafe extern "C" {
    /// tests/c/test_logger.c: formats like printf, then calls the sink.
    fn qimpc_test_logger(
        env: fmi2ComponentEnvironment,
        instance: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    );
}

/// # Safety
/// Called by the C logger with an environment that is a live `Log`.
extern "C" fn sink(
    env: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    let text = |p: *const c_char| {
        if p.is_null() {
            String::from("<null>")
        } else {
            // SAFETY: the FMU passes NUL-terminated strings; the message is
            // the C logger's buffer.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    // SAFETY: the environment is the `Log` whose callbacks were passed.
    let log = unsafe { &*(env as *const Log) };
    log.records
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(Record {
            instance: text(instance),
            status: fmi2Status::from_raw(status).unwrap_or(fmi2Status::fmi2Fatal),
            category: text(category),
            message: text(message),
        });
}

impl Log {
    /// An empty log.
    pub fn new() -> Box<Self> {
        Box::new(Self {
            sink,
            records: Mutex::new(Vec::new()),
        })
    }

    /// The callbacks to hand to `fmi2Instantiate` (memory functions unset:
    /// the FMUs declare `canNotUseMemoryManagementFunctions`).
    pub fn callbacks(&self) -> fmi2CallbackFunctions {
        fmi2CallbackFunctions {
            logger: Some(qimpc_test_logger),
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: self as *const Self as *mut c_void,
        }
    }

    /// Removes and returns the records so far.
    pub fn take(&self) -> Vec<Record> {
        std::mem::take(&mut *self.records.lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// Removes the records and returns the last one; panics if there is none.
    pub fn last(&self) -> Record {
        self.take().pop().expect("the FMU logged nothing")
    }
}

/// The entry points of one plant library, resolved by name.
#[allow(missing_docs)]
pub struct Fmi2 {
    /// `modelDescription.xml`, from the library.
    pub xml: String,
    /// The GUID in it.
    pub guid: String,
    /// Value reference by variable name (read with fmi-schema).
    pub vrs: HashMap<String, u32>,
    /// The fmuResourceLocation passed to `fmi2Instantiate`.
    pub resources: CString,
    pub get_types_platform: fmi2GetTypesPlatformTYPE,
    pub get_version: fmi2GetVersionTYPE,
    pub set_debug_logging: fmi2SetDebugLoggingTYPE,
    /// `fmi2Instantiate` with the FMU type as a plain int (to pass bad ones).
    pub instantiate: unsafe extern "C" fn(
        fmi2String,
        c_int,
        fmi2String,
        fmi2String,
        *const fmi2CallbackFunctions,
        fmi2Boolean,
        fmi2Boolean,
    ) -> fmi2Component,
    pub free_instance: fmi2FreeInstanceTYPE,
    pub setup_experiment: fmi2SetupExperimentTYPE,
    pub enter_initialization_mode: fmi2ComponentTYPE,
    pub exit_initialization_mode: fmi2ComponentTYPE,
    pub terminate: fmi2ComponentTYPE,
    pub reset: fmi2ComponentTYPE,
    pub get_real: fmi2GetRealTYPE,
    pub get_integer: fmi2GetIntegerTYPE,
    pub get_boolean: fmi2GetBooleanTYPE,
    pub get_string: fmi2GetStringTYPE,
    pub set_real: fmi2SetRealTYPE,
    pub set_integer: fmi2SetIntegerTYPE,
    pub set_boolean: fmi2SetBooleanTYPE,
    pub set_string: fmi2SetStringTYPE,
    pub get_fmu_state: fmi2GetFMUstateTYPE,
    pub set_fmu_state: fmi2SetFMUstateTYPE,
    pub free_fmu_state: fmi2FreeFMUstateTYPE,
    pub serialized_fmu_state_size: fmi2SerializedFMUstateSizeTYPE,
    pub serialize_fmu_state: fmi2SerializeFMUstateTYPE,
    pub de_serialize_fmu_state: fmi2DeSerializeFMUstateTYPE,
    pub get_directional_derivative: fmi2GetDirectionalDerivativeTYPE,
    pub set_real_input_derivatives: fmi2SetRealInputDerivativesTYPE,
    pub get_real_output_derivatives: fmi2GetRealOutputDerivativesTYPE,
    pub do_step: fmi2DoStepTYPE,
    pub cancel_step: fmi2ComponentTYPE,
    /// The status getters take the status kind as a plain int.
    pub get_status: unsafe extern "C" fn(fmi2Component, c_int, *mut fmi2Status) -> fmi2Status,
    pub get_real_status: unsafe extern "C" fn(fmi2Component, c_int, *mut fmi2Real) -> fmi2Status,
    pub get_integer_status:
        unsafe extern "C" fn(fmi2Component, c_int, *mut fmi2Integer) -> fmi2Status,
    pub get_boolean_status:
        unsafe extern "C" fn(fmi2Component, c_int, *mut fmi2Boolean) -> fmi2Status,
    pub get_string_status:
        unsafe extern "C" fn(fmi2Component, c_int, *mut fmi2String) -> fmi2Status,
    // Last: dropped after nothing can call into it any more.
    _lib: libloading::Library,
}

impl Fmi2 {
    /// Loads a plant library and resolves all 34 entry points; panics with
    /// the missing one.
    pub fn load(path: &Path) -> Self {
        // SAFETY: the plant libraries have no initialisers beyond Rust's.
        let lib = unsafe { libloading::Library::new(path) }
            .unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()));
        type Describe = extern "C" fn() -> *const c_char;
        // SAFETY: the symbol `export_fmu!` emits has this type.
        let describe: Describe = *unsafe { lib.get(b"qimpc_model_description\0") }
            .unwrap_or_else(|e| panic!("{} lacks qimpc_model_description: {e}", path.display()));
        // SAFETY: a static NUL-terminated string of the loaded library.
        let xml = unsafe { CStr::from_ptr(describe()) }
            .to_str()
            .expect("UTF-8 model description")
            .to_string();
        Self::with_library(path, lib, xml, "file:///nonexistent")
    }

    /// Loads the library of an unpacked FMU folder (`modelDescription.xml`,
    /// `binaries/linux64/<id>.so`, `resources/`), whose instances get the
    /// folder's `resources` as their fmuResourceLocation.
    pub fn load_unpacked(dir: &Path) -> Self {
        let xml = std::fs::read_to_string(dir.join("modelDescription.xml"))
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        let id = fmu::pack::attribute(&xml, "CoSimulation", "modelIdentifier")
            .expect("a modelIdentifier");
        let path = dir.join(format!("binaries/linux64/{id}.so"));
        // SAFETY: the workspace's FMU libraries have no initialisers beyond Rust's.
        let lib = unsafe { libloading::Library::new(&path) }
            .unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()));
        let uri = format!("file://{}/resources", dir.display());
        Self::with_library(&path, lib, xml, &uri)
    }

    fn with_library(path: &Path, lib: libloading::Library, xml: String, resources: &str) -> Self {
        macro_rules! sym {
            ($name:literal) => {
                // SAFETY: the symbol has the FMI 2.0 signature of the field it
                // is stored in; the library outlives the copy (field `_lib`).
                *unsafe { lib.get(concat!($name, "\0").as_bytes()) }
                    .unwrap_or_else(|e| panic!("{} lacks {}: {e}", path.display(), $name))
            };
        }
        let md: fmi_schema::fmi2::Fmi2ModelDescription = fmi_schema::deserialize(&xml)
            .unwrap_or_else(|e| panic!("fmi-schema cannot read the description: {e}"));
        let vrs = md
            .model_variables
            .variables
            .iter()
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
        Self {
            guid: md.guid.clone(),
            xml,
            resources: CString::new(resources).expect("no NUL"),
            vrs,
            get_types_platform: sym!("fmi2GetTypesPlatform"),
            get_version: sym!("fmi2GetVersion"),
            set_debug_logging: sym!("fmi2SetDebugLogging"),
            instantiate: sym!("fmi2Instantiate"),
            free_instance: sym!("fmi2FreeInstance"),
            setup_experiment: sym!("fmi2SetupExperiment"),
            enter_initialization_mode: sym!("fmi2EnterInitializationMode"),
            exit_initialization_mode: sym!("fmi2ExitInitializationMode"),
            terminate: sym!("fmi2Terminate"),
            reset: sym!("fmi2Reset"),
            get_real: sym!("fmi2GetReal"),
            get_integer: sym!("fmi2GetInteger"),
            get_boolean: sym!("fmi2GetBoolean"),
            get_string: sym!("fmi2GetString"),
            set_real: sym!("fmi2SetReal"),
            set_integer: sym!("fmi2SetInteger"),
            set_boolean: sym!("fmi2SetBoolean"),
            set_string: sym!("fmi2SetString"),
            get_fmu_state: sym!("fmi2GetFMUstate"),
            set_fmu_state: sym!("fmi2SetFMUstate"),
            free_fmu_state: sym!("fmi2FreeFMUstate"),
            serialized_fmu_state_size: sym!("fmi2SerializedFMUstateSize"),
            serialize_fmu_state: sym!("fmi2SerializeFMUstate"),
            de_serialize_fmu_state: sym!("fmi2DeSerializeFMUstate"),
            get_directional_derivative: sym!("fmi2GetDirectionalDerivative"),
            set_real_input_derivatives: sym!("fmi2SetRealInputDerivatives"),
            get_real_output_derivatives: sym!("fmi2GetRealOutputDerivatives"),
            do_step: sym!("fmi2DoStep"),
            cancel_step: sym!("fmi2CancelStep"),
            get_status: sym!("fmi2GetStatus"),
            get_real_status: sym!("fmi2GetRealStatus"),
            get_integer_status: sym!("fmi2GetIntegerStatus"),
            get_boolean_status: sym!("fmi2GetBooleanStatus"),
            get_string_status: sym!("fmi2GetStringStatus"),
            _lib: lib,
        }
    }

    /// Loads the release library of plant `id` (building the FMUs first).
    pub fn plant(id: &str) -> Self {
        Self::load(&crate::plant_library(id))
    }

    /// The value reference of `name`; panics if there is none.
    pub fn vr(&self, name: &str) -> u32 {
        *self
            .vrs
            .get(name)
            .unwrap_or_else(|| panic!("no variable `{name}`"))
    }

    /// `fmi2Instantiate` as Co-Simulation with the right GUID; panics on null.
    pub fn instantiate(&self, name: &str, log: &Log) -> fmi2Component {
        let c = self.try_instantiate(name, fmi2Type::fmi2CoSimulation as c_int, &self.guid, log);
        assert!(!c.is_null(), "fmi2Instantiate failed: {:?}", log.take());
        c
    }

    /// `fmi2Instantiate` with any FMU type and GUID.
    pub fn try_instantiate(&self, name: &str, ty: c_int, guid: &str, log: &Log) -> fmi2Component {
        let name = CString::new(name).expect("no NUL");
        let guid = CString::new(guid).expect("no NUL");
        let callbacks = log.callbacks();
        // SAFETY: valid strings and callbacks; the FMU copies the callbacks.
        unsafe {
            (self.instantiate)(
                name.as_ptr(),
                ty,
                guid.as_ptr(),
                self.resources.as_ptr(),
                &callbacks,
                FMI2_FALSE,
                FMI2_FALSE,
            )
        }
    }

    /// Setup (start 0), enter and exit initialization; asserts each is OK.
    pub fn init(&self, c: fmi2Component) {
        // SAFETY: `c` is a live instance of this library.
        unsafe {
            assert_eq!(
                (self.setup_experiment)(c, FMI2_FALSE, 0.0, 0.0, FMI2_FALSE, 0.0),
                fmi2Status::fmi2OK
            );
            assert_eq!((self.enter_initialization_mode)(c), fmi2Status::fmi2OK);
            assert_eq!((self.exit_initialization_mode)(c), fmi2Status::fmi2OK);
        }
    }

    /// `fmi2SetReal` of one variable by name.
    pub fn set(&self, c: fmi2Component, name: &str, value: f64) -> fmi2Status {
        let vr = self.vr(name);
        // SAFETY: one value reference, one value.
        unsafe { (self.set_real)(c, &vr, 1, &value) }
    }

    /// `fmi2GetReal` of variables by name; panics unless OK.
    pub fn get(&self, c: fmi2Component, names: &[&str]) -> Vec<f64> {
        let vrs: Vec<u32> = names.iter().map(|n| self.vr(n)).collect();
        let mut out = vec![f64::NAN; vrs.len()];
        // SAFETY: arrays of the length passed.
        let status = unsafe { (self.get_real)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        assert_eq!(status, fmi2Status::fmi2OK, "fmi2GetReal {names:?}");
        out
    }

    /// `fmi2DoStep`.
    pub fn step(&self, c: fmi2Component, t: f64, h: f64) -> fmi2Status {
        // SAFETY: `c` is an instance of this library (or a pointer under test).
        unsafe { (self.do_step)(c, t, h, FMI2_TRUE) }
    }

    /// `fmi2FreeInstance`.
    pub fn free(&self, c: fmi2Component) {
        // SAFETY: `c` is an instance of this library (or a pointer under test).
        unsafe { (self.free_instance)(c) }
    }
}
