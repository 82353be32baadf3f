//! The FMU's exported C functions, declared as a host declares them, for the tests that
//! link the crate in and call its C ABI in the test process (allocations, panic injection).
// The standard's names; each test calls its own subset.
#![allow(non_snake_case, dead_code)]

use std::ffi::{CStr, CString};

use fmi_sys::fmi2::*;

extern "C" {
    pub fn fmi2Instantiate(
        name: fmi2String,
        kind: fmi2Type,
        guid: fmi2String,
        resources: fmi2String,
        functions: *const fmi2CallbackFunctions,
        visible: fmi2Boolean,
        logging_on: fmi2Boolean,
    ) -> fmi2Component;
    pub fn fmi2FreeInstance(c: fmi2Component);
    pub fn fmi2SetupExperiment(
        c: fmi2Component,
        td: fmi2Boolean,
        tol: f64,
        t0: f64,
        sd: fmi2Boolean,
        t1: f64,
    ) -> fmi2Status;
    pub fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status;
    pub fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status;
    pub fn fmi2SetInteger(c: fmi2Component, vr: *const u32, n: usize, v: *const i32) -> fmi2Status;
    pub fn fmi2SetReal(c: fmi2Component, vr: *const u32, n: usize, v: *const f64) -> fmi2Status;
    pub fn fmi2GetReal(c: fmi2Component, vr: *const u32, n: usize, v: *mut f64) -> fmi2Status;
    pub fn fmi2SetRealInputDerivatives(
        c: fmi2Component,
        vr: *const u32,
        n: usize,
        o: *const i32,
        v: *const f64,
    ) -> fmi2Status;
    pub fn fmi2DoStep(c: fmi2Component, t: f64, h: f64, no_set: fmi2Boolean) -> fmi2Status;
    pub fn fmi2Reset(c: fmi2Component) -> fmi2Status;
    pub fn fmi2GetDirectionalDerivative(
        c: fmi2Component,
        unknown: *const u32,
        n_unknown: usize,
        known: *const u32,
        n_known: usize,
        seed: *const f64,
        out: *mut f64,
    ) -> fmi2Status;
}

/// A logger with the fixed arguments the FMU passes (it formats its messages itself).
pub type FixedLogger = unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String);

/// The callbacks of an instance that logs through `logger`. The FMU passes fully formatted
/// messages, so a fixed-argument function serves as the variadic logger (sound on the
/// x86-64 System V ABI).
pub fn callbacks(logger: FixedLogger) -> fmi2CallbackFunctions {
    type Variadic = unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    fmi2CallbackFunctions {
        logger: Some(unsafe { std::mem::transmute::<FixedLogger, Variadic>(logger) }),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    }
}

/// fmi2Instantiate of sabb.fmu (its GUID) as a co-simulation slave, not visible, logging off.
pub unsafe fn instantiate(name: &CStr, functions: &fmi2CallbackFunctions) -> fmi2Component {
    unsafe { instantiate_guid(name, functions, sabb::fmi::variables::GUID) }
}

/// fmi2Instantiate of the FMU with `guid` (sabb's or the element's).
pub unsafe fn instantiate_guid(name: &CStr, functions: &fmi2CallbackFunctions, guid: &str) -> fmi2Component {
    let guid = CString::new(guid).unwrap();
    unsafe {
        fmi2Instantiate(name.as_ptr(), fmi2Type_fmi2CoSimulation, guid.as_ptr(), std::ptr::null(), functions, 0, 0)
    }
}
