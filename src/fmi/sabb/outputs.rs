//! sabb.fmu's outputs: the one map from value reference to quantity, and where each
//! quantity is read: the state, the evaluated equations of motion, or all outputs.

use crate::bearing::dynamics::{shaft_angle, velocity};
use crate::bearing::{Evaluation, State};
use crate::simulation::Outputs;
use crate::solver::Stats;

use super::super::variables::vr;

/// What an output of sabb.fmu is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Quantity {
    Displacement,
    Velocity,
    Acceleration,
    RestoringForce,
    SecantStiffness,
    TangentStiffness,
    TransmittedForce,
    ShaftAngle,
    CageSpeed,
    MaxContactLoad,
    LoadedBalls,
    RhsEvaluations,
    Steps,
}

/// An output: its quantity and, of a vector (or the two rows), the component.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Output {
    pub quantity: Quantity,
    pub component: usize,
}

/// The output with value reference `r`, if `r` is one.
#[inline]
pub(super) fn output(r: u32) -> Option<Output> {
    use Quantity::*;
    let vector = |quantity, first: u32| Output { quantity, component: (r - first) as usize };
    let scalar = |quantity| Output { quantity, component: 0 };
    Some(match r {
        vr::DELTA_X..=vr::DELTA_Z => vector(Displacement, vr::DELTA_X),
        vr::V_X..=vr::V_Z => vector(Velocity, vr::V_X),
        vr::A_X..=vr::A_Z => vector(Acceleration, vr::A_X),
        vr::FB_X..=vr::FB_Z => vector(RestoringForce, vr::FB_X),
        vr::K_X..=vr::K_Z => vector(SecantStiffness, vr::K_X),
        vr::KT_X..=vr::KT_Z => vector(TangentStiffness, vr::KT_X),
        vr::FT_X..=vr::FT_Z => vector(TransmittedForce, vr::FT_X),
        vr::THETA_S => scalar(ShaftAngle),
        vr::OMEGA_C => scalar(CageSpeed),
        vr::Q_MAX => scalar(MaxContactLoad),
        vr::N_LOADED_1 => Output { quantity: LoadedBalls, component: 0 },
        vr::N_LOADED_2 => Output { quantity: LoadedBalls, component: 1 },
        vr::SOLVER_RHS_EVALUATIONS => scalar(RhsEvaluations),
        vr::SOLVER_STEPS => scalar(Steps),
        _ => return None,
    })
}

impl Output {
    /// The value, if the state alone gives it (δ, v, θ_s).
    #[inline]
    pub fn in_state(self, y: &State) -> Option<f64> {
        let c = self.component;
        match self.quantity {
            Quantity::Displacement => Some(y[c]),
            Quantity::Velocity => Some(y[3 + c]),
            Quantity::ShaftAngle => Some(shaft_angle(y)),
            _ => None,
        }
    }

    /// The value, if the state and the equations of motion evaluated there give it.
    pub fn in_evaluation(self, e: &Evaluation, y: &State) -> Option<f64> {
        let c = self.component;
        match self.quantity {
            Quantity::Acceleration => Some(e.acceleration[c]),
            Quantity::RestoringForce => Some(e.restoring_force[c]),
            Quantity::TangentStiffness => Some(e.tangent_diagonal[c]),
            Quantity::TransmittedForce => Some(e.transmitted_force(&velocity(y))[c]),
            _ => None,
        }
    }

    /// The value among all outputs and the integrator's work counters.
    pub fn in_outputs(self, o: &Outputs, stats: Stats) -> f64 {
        let c = self.component;
        match self.quantity {
            Quantity::Displacement => o.displacement[c],
            Quantity::Velocity => o.velocity[c],
            Quantity::Acceleration => o.acceleration[c],
            Quantity::RestoringForce => o.restoring_force[c],
            Quantity::SecantStiffness => o.secant_stiffness[c],
            Quantity::TangentStiffness => o.tangent_stiffness[c],
            Quantity::TransmittedForce => o.transmitted_force[c],
            Quantity::ShaftAngle => o.shaft_angle,
            Quantity::CageSpeed => o.cage_speed,
            Quantity::MaxContactLoad => o.max_contact_load,
            Quantity::LoadedBalls => o.loaded_balls[c] as f64,
            Quantity::RhsEvaluations => stats.rhs_evaluations as f64,
            Quantity::Steps => stats.accepted_steps as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi::variables::{Causality, VARIABLES};

    #[test]
    fn every_output_and_nothing_else_has_a_quantity() {
        for v in VARIABLES {
            assert_eq!(output(v.vr).is_some(), v.causality == Causality::Output, "{}", v.name);
        }
    }
}
