//! A shaft on a double-row self-aligning ball bearing (Zhuo, Zhou & Yang,
//! J. Sound Vib. 2014) as FMI 2.0 co-simulation FMUs: sabb.fmu (the shaft on its bearing)
//! and sabb_element.fmu (the bearing as a force element). docs/model.md is the model.
//!
//! Three rooms:
//! - [`bearing`]: the physics — contact law, stiffness, equations of motion,
//!   static equilibrium. Safe Rust, no FMI.
//! - [`solver`]: time integrators behind one trait.
//! - [`fmi`]: the FMI 2.0 layer — the only `unsafe`, thin.
//!
//! [`simulation`] ties the first two together for Rust users and tests.

// No `unsafe` anywhere but the C ABI (src/fmi/abi.rs, which allows it for itself).
#![deny(unsafe_code)]

pub mod bearing;
mod bits;
pub mod fmi;
pub mod simulation;
pub mod solver;
