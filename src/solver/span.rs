//! One accepted step, with what it takes to read the solution anywhere inside it.
//!
//! Where a master's communication step is shorter than the step the error control
//! allows, stepping to every communication point costs a step each, bounded by the master
//! and not by accuracy. A caller can instead take the step the controller proposes and
//! read the communication points inside it from the cubic Hermite interpolant of its
//! ends, y and f = y' at t0 and t1: interpolation error O(h⁴), the order of the
//! steps' own error estimate (order 3).
//!
//! How far off the interpolant is inside the step shows at its midpoint: there the cubic's
//! derivative is exact to O(h⁴), so f at the interpolated state minus that derivative is
//! J·(the interpolation error) — in a stiff problem the amplified error that an output
//! computed from the interpolated state (an acceleration) carries. [`StepSpan::midpoint_defect`]
//! measures it for a caller to accept the step as an interpolant or not.

use super::Vector;

/// How finely [`StepSpan::at`] resolves the fraction of the step it reads: 2³², far
/// below what the interpolant's error can see (a step of 1e-4 s read 2e-14 s off), far
/// above the rounding of a communication point.
const FRACTION_RESOLUTION: f64 = 4_294_967_296.0;

/// An accepted step from (t0, y0) to (t1, y1), with f = y' at both ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepSpan<const N: usize> {
    pub t0: f64,
    pub y0: Vector<N>,
    pub f0: Vector<N>,
    pub t1: f64,
    pub y1: Vector<N>,
    pub f1: Vector<N>,
}

impl<const N: usize> StepSpan<N> {
    /// Whether t is inside the step, ends included.
    pub fn holds(&self, t: f64) -> bool {
        self.t0 <= t && t <= self.t1
    }

    /// The solution at t in [t0, t1]: the cubic Hermite interpolant, exactly y0 and y1
    /// at the ends. It is read at the fraction of the step rounded to
    /// [`FRACTION_RESOLUTION`], so that masters whose communication points differ in
    /// their last bits (fmpy's step sizes are differences of multiples of the interval)
    /// read the same state.
    pub fn at(&self, t: f64) -> Vector<N> {
        let h = self.t1 - self.t0;
        let s = ((t - self.t0) / h * FRACTION_RESOLUTION).round() / FRACTION_RESOLUTION;
        if s >= 1.0 {
            return self.y1;
        }
        if s <= 0.0 {
            return self.y0;
        }
        let r = 1.0 - s;
        // The Hermite basis: h00 = (1 + 2s)(1 − s)², h10 = s(1 − s)², h01 = s²(3 − 2s), h11 = −s²(1 − s).
        let (h00, h10, h01, h11) = ((1.0 + 2.0 * s) * r * r, s * r * r, s * s * (3.0 - 2.0 * s), -s * s * r);
        self.y0 * h00 + self.f0 * (h * h10) + self.y1 * h01 + self.f1 * (h * h11)
    }

    /// The middle of the step.
    pub fn midpoint(&self) -> f64 {
        0.5 * (self.t0 + self.t1)
    }

    /// The interpolant's defect at the midpoint as a state error over the step:
    /// h·(f_mid − y'(mid)), with `f_mid` = f at (midpoint, at(midpoint)) and y'(mid) the
    /// cubic's derivative there, 1.5·(y1 − y0)/h − (f0 + f1)/4.
    pub fn midpoint_defect(&self, f_mid: &Vector<N>) -> Vector<N> {
        let h = self.t1 - self.t0;
        (f_mid - (self.y1 - self.y0) * (1.5 / h) + (self.f0 + self.f1) * 0.25) * h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The span of y = (sin t, cos t) from t0 over h.
    fn sine(t0: f64, h: f64) -> StepSpan<2> {
        let y = |t: f64| Vector::<2>::new(t.sin(), t.cos());
        let f = |t: f64| Vector::<2>::new(t.cos(), -t.sin());
        StepSpan { t0, y0: y(t0), f0: f(t0), t1: t0 + h, y1: y(t0 + h), f1: f(t0 + h) }
    }

    #[test]
    fn the_interpolant_has_order_four_and_keeps_the_ends() {
        // Worst error over the step at h and h/2: a ratio of 16 for an O(h⁴) error.
        // Measured: 2.6e-6 at h = 0.1, ratio 16.0.
        let worst = |h: f64| {
            let span = sine(0.3, h);
            (0..=100)
                .map(|i| {
                    let t = 0.3 + h * i as f64 / 100.0;
                    (span.at(t)[0] - t.sin()).abs().max((span.at(t)[1] - t.cos()).abs())
                })
                .fold(0.0, f64::max)
        };
        let (e1, e2) = (worst(0.1), worst(0.05));
        println!("{e1:e} {e2:e} {}", e1 / e2);
        assert!(e1 < 1e-5 && (14.0..18.0).contains(&(e1 / e2)), "{e1:e} {e2:e}");
        let span = sine(0.3, 0.1);
        // On the exact f the defect is the derivative's error, O(h⁵) as a state error.
        let mid = span.midpoint();
        let defect = span.midpoint_defect(&Vector::<2>::new(mid.cos(), -mid.sin()));
        assert!(defect.amax() < 1e-7, "{defect}");
        // A point a few ulps off reads the same state.
        let t = 0.3 + 0.1 * 0.37;
        assert_eq!(span.at(t), span.at(f64::from_bits(t.to_bits() + 3)));
        assert_eq!(span.at(span.t0), span.y0);
        assert_eq!(span.at(span.t1), span.y1);
        assert!(span.holds(0.3) && span.holds(0.4) && !span.holds(0.41) && !span.holds(0.29));
    }
}
