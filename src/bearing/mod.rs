//! The bearing physics: plain, safe Rust that knows nothing of FMI.
//!
//! - [`params`]: parameters (Table 2) and their validation;
//! - [`contact`]: the contact law — kinematics, clearance, waviness, Hertz, F_b, stiffness;
//! - [`spall`]: localized defects on either race, which the contact law sees as clearance;
//! - [`dynamics`]: equations of motion and their Jacobian;
//! - [`equilibrium`]: the static equilibrium that starts every run;
//! - [`element`]: the bearing as a force element (journal motion in, force out).

pub mod contact;
pub mod dynamics;
pub mod element;
pub mod equilibrium;
pub mod params;
pub mod spall;

pub use contact::{BallContact, Bearing, ContactJacobian, ContactSummary};
pub use dynamics::{Evaluation, InputRamp, Inputs, State};
pub use element::{ElementForce, ElementForces};
pub use equilibrium::Equilibrium;
pub use params::{BearingError, BearingParams, DampingLaw, Spall, SpallProfile};
