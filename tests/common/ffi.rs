//! The FMU's exported C functions for the tests that link the crate in and call its C
//! ABI in the test process (allocations, panic injection), and the callbacks they pass.
// The standard's names; each test calls its own subset.
#![allow(non_snake_case, dead_code)]

use std::ffi::{CStr, CString};

use fmi_sys::fmi2::*;

/// The crate's own exported functions, declared once, in src/fmi/abi.rs (where each is
/// checked against its fmi-sys typedef).
pub use sabb::fmi::abi::*;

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
    unsafe { instantiate_as(name, functions, guid, fmi2Type_fmi2CoSimulation) }
}

/// fmi2Instantiate of the FMU with `guid` for the interface `kind` (fmi2Type).
pub unsafe fn instantiate_as(
    name: &CStr,
    functions: &fmi2CallbackFunctions,
    guid: &str,
    kind: fmi2Type,
) -> fmi2Component {
    let guid = CString::new(guid).unwrap();
    unsafe { fmi2Instantiate(name.as_ptr(), kind, guid.as_ptr(), std::ptr::null(), functions, 0, 0) }
}
