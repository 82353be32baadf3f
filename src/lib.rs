//! A shaft on a double-row self-aligning ball bearing (Zhuo, Zhou & Yang,
//! J. Sound Vib. 2014) as an FMI 2.0 co-simulation FMU.
//!
//! Three rooms:
//! - [`bearing`]: the physics — contact law, stiffness, equations of motion,
//!   static equilibrium. Safe Rust, no FMI.
//! - [`solver`]: time integrators behind one trait.
//! - [`fmi`]: the FMI 2.0 layer — the only `unsafe`, thin.
//!
//! [`simulation`] ties the first two together for Rust users and tests.

pub mod bearing;
pub mod fmi;
pub mod simulation;
pub mod solver;
