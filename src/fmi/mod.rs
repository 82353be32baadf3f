//! The FMI 2.0 co-simulation layer: the only `unsafe` in the crate.
//!
//! - [`variables`]: the variable table (generated from modelDescription/variables.toml);
//! - [`instance`]: one FMU instance — state machine, argument checks, get/set by value reference;
//! - [`state`]: FMU state snapshots and their serialized, checksummed form;
//! - `abi`: the exported `extern "C"` functions, thin wrappers over [`instance`].

mod abi;
pub mod instance;
pub mod state;
pub mod variables;
