//! The bearing's equations as an [`OdeProblem`] for the integrators: the equations of
//! motion with inputs ramping over a step, the contact switches that end the adaptive
//! steps, and a cache of what one contact sweep gives for the states asked about twice.

use std::cell::{Cell, RefCell};

use nalgebra::Vector3;

use crate::bearing::contact::{Angles, ContactJacobian};
use crate::bearing::dynamics::{displacement, shaft_angle, ContactResponse, State, N_STATES};
use crate::bearing::{Bearing, Evaluation, InputRamp, Inputs};
use crate::solver::{JacobianShape, Linearization, OdeProblem, Switch};

/// The bearing's equations of motion with inputs ramping over the step.
pub struct BearingProblem<'a> {
    pub bearing: &'a Bearing,
    pub inputs: InputRamp,
    cache: &'a ProblemCache,
    /// The angles that decide which balls are over a spall (see
    /// [`Angles::with_spall_window`]); `None`: the shaft angle of each evaluation.
    spall_window: Option<Angles>,
    /// Told of every accepted step (see [`OdeProblem::step_accepted`]).
    observer: Option<&'a dyn Fn(f64, &State)>,
}

/// What a [`BearingProblem`] remembers of the states it was asked about. Every entry is
/// keyed by the exact state or shaft angle and depends on the bearing alone, so a cache
/// may serve every problem of one bearing, across steps, inputs and restored states,
/// and the results are always the ones computed afresh.
#[derive(Clone, Debug)]
pub struct ProblemCache {
    /// The contact functions at the two states last asked about: the end of one step
    /// is usually the start of the next, so a step costs one contact sweep, not two.
    switch: RefCell<[(State, [f64; MAX_BALLS]); 2]>,
    /// The angles of the last two shaft angles asked about: the stages at t + h, the
    /// end state's contact test and the next step's linearization share one θ_s.
    angles: Cell<[(f64, Angles); 2]>,
    /// The contact response at the last (δ, θ_s) evaluated: the end of a communication
    /// step, evaluated for its outputs, is the first stage of the next step.
    response: Cell<(Vector3<f64>, f64, ContactResponse)>,
    /// The contact Jacobian at the last (δ, θ_s) linearized at, or evaluated at for a step
    /// to start there ([`BearingProblem::evaluation_to_linearize`]): the end of a step
    /// taken ahead is the next one's start, and one sweep serves both.
    jacobian: RefCell<(Vector3<f64>, f64, ContactJacobian)>,
}

/// Two empty contact-function slots: NaN never equals a state.
fn no_contact_functions() -> [(State, [f64; MAX_BALLS]); 2] {
    let empty = (State::repeat(f64::NAN), [0.0; MAX_BALLS]);
    [empty, empty]
}

impl Default for ProblemCache {
    fn default() -> Self {
        // NaN never equals a state or an angle, so the cache starts empty.
        Self {
            switch: RefCell::new(no_contact_functions()),
            angles: Cell::new([(f64::NAN, Angles::default()); 2]),
            response: Cell::new(no_response()),
            jacobian: RefCell::new(no_jacobian()),
        }
    }
}

/// An empty contact-Jacobian slot: NaN never equals an angle.
fn no_jacobian() -> (Vector3<f64>, f64, ContactJacobian) {
    let (v, m) = (Vector3::zeros(), nalgebra::Matrix3::zeros());
    let j =
        ContactJacobian { force: v, tangent: m, diagonal_by_displacement: m, force_by_angle: v, diagonal_by_angle: v };
    (v, f64::NAN, j)
}

/// An empty contact-response slot: NaN never equals an angle.
fn no_response() -> (Vector3<f64>, f64, ContactResponse) {
    let zero = Vector3::zeros();
    (zero, f64::NAN, ContactResponse { restoring_force: zero, tangent_diagonal: zero, damping: zero })
}

impl ProblemCache {
    /// Forgets what depends on a spall window: the contact functions, the contact
    /// response and the contact Jacobian (the angles stay: they depend on θ_s alone).
    pub(crate) fn forget_spall_window(&self) {
        *self.switch.borrow_mut() = no_contact_functions();
        self.response.set(no_response());
        *self.jacobian.borrow_mut() = no_jacobian();
    }
}

impl<'a> BearingProblem<'a> {
    /// `cache` must only ever have served problems of this same `bearing`.
    pub fn new(bearing: &'a Bearing, inputs: InputRamp, cache: &'a ProblemCache) -> Self {
        Self { bearing, inputs, cache, spall_window: None, observer: None }
    }

    /// The same problem, telling `observer` the time and state of every accepted step.
    pub fn observed_by(mut self, observer: Option<&'a dyn Fn(f64, &State)>) -> Self {
        self.observer = observer;
        self
    }

    /// The same problem with the balls over a spall those at `window`, all along: for a
    /// stretch of time between two edges of a spall's window. The contact functions the
    /// cache holds were taken with other balls over the spall, and are forgotten.
    pub fn with_spall_window(mut self, window: Angles) -> Self {
        self.cache.forget_spall_window();
        self.spall_window = Some(window);
        self
    }

    /// `bearing.angles(theta_s)`, from the cache when it holds that very θ_s.
    fn cached_angles(&self, theta_s: f64) -> Angles {
        let cache = self.cache.angles.get();
        for (key, angles) in cache {
            if key == theta_s {
                return angles;
            }
        }
        let angles = self.bearing.angles(theta_s);
        self.cache.angles.set([(theta_s, angles), cache[0]]);
        angles
    }

    /// [`BearingProblem::cached_angles`] with the spall window applied.
    fn angles(&self, theta_s: f64) -> Angles {
        let angles = self.cached_angles(theta_s);
        match &self.spall_window {
            Some(window) => angles.with_spall_window(window),
            None => angles,
        }
    }
}

impl BearingProblem<'_> {
    /// The equations of motion at state y with inputs u, bit for bit [`Bearing::evaluate`]
    /// (with the spall window, if any).
    pub fn evaluation(&self, y: &State, u: &Inputs) -> Evaluation {
        let (q, theta) = (displacement(y), shaft_angle(y));
        let angles = self.angles(theta);
        let (key_q, key_theta, cached) = self.cache.response.get();
        let response = if key_q == q && key_theta == theta {
            cached
        } else {
            let held = self.cache.jacobian.borrow();
            let r = if held.0 == q && held.1 == theta {
                self.bearing.contact_response_from(&q, &angles, &held.2)
            } else {
                self.bearing.contact_response(&q, &angles)
            };
            drop(held);
            self.cache.response.set((q, theta, r));
            r
        };
        self.bearing.evaluate_from(y, u, &angles, &response)
    }

    /// [`BearingProblem::evaluation`] at a state where a step is to start: the same bits,
    /// from the contact Jacobian that the step's linearization then finds in the cache.
    pub fn evaluation_to_linearize(&self, y: &State, u: &Inputs) -> Evaluation {
        self.contact_jacobian(y, &self.angles(shaft_angle(y)));
        self.evaluation(y, u)
    }

    /// The contact Jacobian at y's δ and θ_s, from the cache when it holds them.
    fn contact_jacobian(&self, y: &State, angles: &Angles) -> ContactJacobian {
        let (q, theta) = (displacement(y), shaft_angle(y));
        {
            // Compared in place: a miss (every step of a communication step that holds
            // several) copies nothing out.
            let held = self.cache.jacobian.borrow();
            if held.0 == q && held.1 == theta {
                return held.2;
            }
        }
        let j = self.bearing.contact_jacobian(&q, angles);
        *self.cache.jacobian.borrow_mut() = (q, theta, j);
        j
    }
}

impl OdeProblem<N_STATES> for BearingProblem<'_> {
    #[inline]
    fn rhs(&self, t: f64, y: &State) -> State {
        let u = self.inputs.at(t);
        self.evaluation(y, &u).state_derivative(y, &u)
    }

    /// The evaluation shares its contact sweep with the step's linearization (see
    /// [`BearingProblem::evaluation_to_linearize`]); f is NaN where a ball force, the
    /// tangent stiffness or the acceleration is not finite.
    fn rhs_at_step_start(&self, t: f64, y: &State) -> State {
        let u = self.inputs.at(t);
        let e = self.evaluation_to_linearize(y, &u);
        if e.finite() {
            e.state_derivative(y, &u)
        } else {
            State::repeat(f64::NAN)
        }
    }

    fn linearize(&self, t: f64, y: &State) -> Linearization<N_STATES> {
        let angles = self.angles(shaft_angle(y));
        let l = self.bearing.linearize_from(t, y, &self.inputs, &angles, &self.contact_jacobian(y, &angles));
        Linearization { f: l.f, dfdy: l.dfdy, dfdt: l.dfdt }
    }

    fn jacobian_shape(&self) -> JacobianShape {
        JacobianShape::SecondOrderWithClock
    }

    #[inline]
    fn step_accepted(&self, t: f64, y: &State) {
        if let Some(observe) = self.observer {
            observe(t, y);
        }
    }

    /// A ball coming into or out of contact (Q ∝ δ^1.5 and the tangent damping ∝ δ^0.5).
    fn first_switch(&self, _t0: f64, y0: &State, _t1: f64, y1: &State) -> Option<Switch> {
        let n = self.bearing.ball_count();
        let mut cache = self.cache.switch.borrow_mut();
        // The slot that holds y0, if one does; the other one takes y1.
        let start = if cache[0].0 == *y0 { 0 } else { 1 };
        if cache[start].0 != *y0 {
            let (key, g) = &mut cache[start];
            self.bearing.contact_functions(&displacement(y0), &self.angles(shaft_angle(y0)), &mut g[..n]);
            *key = *y0;
        }
        let [a, b] = &mut *cache;
        let ((_, g0), (key1, g1)) = if start == 0 { (&*a, b) } else { (&*b, a) };
        self.bearing.contact_functions(&displacement(y1), &self.angles(shaft_angle(y1)), &mut g1[..n]);
        *key1 = *y1;
        let (mut first, mut starts) = (None::<f64>, false);
        for (&a, &b) in g0[..n].iter().zip(&g1[..n]) {
            if (a > 0.0) != (b > 0.0) {
                // Linear in between: the contact function moves smoothly with the state.
                let at = (a / (a - b)).clamp(0.0, 1.0);
                first = Some(first.map_or(at, |f| f.min(at)));
                starts |= b > 0.0;
            }
        }
        first.map(|at| Switch { at, starts })
    }
}

/// Most balls a bearing may have, both rows.
const MAX_BALLS: usize = 2 * crate::bearing::params::MAX_BALLS_PER_ROW;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bearing::dynamics::state;
    use crate::bearing::{BearingParams, InputRamp, Inputs};
    use nalgebra::Vector3;

    #[test]
    fn the_bearing_reports_balls_coming_into_contact() {
        // No clearance: at q = 0 every ball just touches; moving down 0.1 µm frees the
        // lower half, moving up 1 µm loads it, a tenth of the way through.
        let bearing = Bearing::new(BearingParams { n_b: 12, ..Default::default() });
        let cache = ProblemCache::default();
        let problem = BearingProblem::new(&bearing, InputRamp::constant(Inputs::default()), &cache);
        let below = state(Vector3::new(0.0, -1e-7, 0.0), Vector3::zeros(), 0.3);
        let above = state(Vector3::new(0.0, 1e-6, 0.0), Vector3::zeros(), 0.3);
        let on = problem.first_switch(0.0, &below, 1e-4, &above).expect("balls come into contact");
        assert!((on.at - 1.0 / 11.0).abs() < 1e-3, "{on:?}");
        assert!(on.starts, "{on:?}");
        // And back, at the mirrored point (where the lower balls come into contact again).
        let back = problem.first_switch(0.0, &above, 1e-4, &below).expect("balls leave contact");
        assert!((back.at - 10.0 / 11.0).abs() < 1e-3, "{back:?}");
        // Moving within the loaded region switches nothing.
        let further = state(Vector3::new(0.0, 2e-6, 0.0), Vector3::zeros(), 0.3);
        assert_eq!(problem.first_switch(0.0, &above, 1e-4, &further), None);
        // Only leaving, with clearance: from 3 µm down to 0.5 µm every loaded ball comes free.
        let clearance = BearingParams { n_b: 12, p_n: 2e-6, ..Default::default() };
        let bearing = Bearing::new(clearance);
        let cache = ProblemCache::default();
        let problem = BearingProblem::new(&bearing, InputRamp::constant(Inputs::default()), &cache);
        let loaded = state(Vector3::new(0.0, 3e-6, 0.0), Vector3::zeros(), 0.3);
        let free = state(Vector3::new(0.0, 0.5e-6, 0.0), Vector3::zeros(), 0.3);
        let off = problem.first_switch(0.0, &loaded, 1e-4, &free).expect("balls leave contact");
        assert!(!off.starts, "{off:?}");
    }

    #[test]
    fn cached_angles_give_the_bearing_own_results() {
        let bearing = Bearing::new(BearingParams { p_irw: 2e-6, n_irw: 7, e: 0.02, ..Default::default() });
        let ramp = InputRamp::constant(Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: 50.0 });
        let cache = ProblemCache::default();
        let problem = BearingProblem::new(&bearing, ramp, &cache);
        let u = ramp.at(0.0);
        let q = Vector3::new(1e-6, 17e-6, 3e-6);
        // Three shaft angles, asked about in an order that hits and misses the cache.
        let ys = [0.3, 0.31, 0.3, 5.0, 0.31, 0.3].map(|theta| state(q, Vector3::new(1e-3, -2e-3, 3e-4), theta));
        for y in &ys {
            assert_eq!(problem.rhs(0.0, y), bearing.state_derivative(y, &u, &bearing.angles(shaft_angle(y))));
            let (l, expected) =
                (problem.linearize(0.0, y), bearing.linearize(0.0, y, &ramp, &bearing.angles(shaft_angle(y))));
            assert_eq!((l.f, l.dfdy, l.dfdt), (expected.f, expected.dfdy, expected.dfdt));
        }
    }
}
