//! Localized defects: a spall on the outer or the inner raceway (docs/model.md §3, Spalls).
//!
//! Where ball k of the spall's row is over it, the ball's A0 is smaller by the depth
//! profile d(u), with u the ball's angle from the spall's centre:
//! u = wrap(ψ_k − φ_or) on the outer race, which stands still, and
//! u = wrap(ψ_k − θ_s − φ_ir) on the inner race, which turns with the shaft.
//!
//! The contact law asks one question per ball of the row ([`SpallShape::under_ball`]);
//! the simulation asks where the next edge of a window is ([`SpallShape::next_edge`]),
//! so that no integration step carries one inside.

use nalgebra::Complex;

use super::params::{BearingParams, Spall, SpallProfile};

/// One spall as the contact law uses it, derived once from its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SpallShape {
    /// Depth h (m).
    depth: f64,
    /// π/Δφ: the half-sine's phase per radian of u.
    scale: f64,
    /// Δφ/2 and cos(Δφ/2): a ball is over the spall when cos u > cos(Δφ/2), |u| < Δφ/2.
    half_width: f64,
    cos_half_width: f64,
    /// The lane of the ball pairs that carries the spall's row: row − 1.
    pub lane: usize,
    /// du/dθ_s: ω_c/ω_s on the outer race, ω_c/ω_s − 1 on the inner one.
    rate: f64,
    /// The offset of u from ψ_c at θ_s = θ0_s, less φ_k: ψ0 − φ on the outer race,
    /// ψ0 − θ0_s − φ on the inner one.
    offset: f64,
    rectangular: bool,
    /// e^{−iφ}: turns e^{iψ_c} (or e^{i(ψ_c − θ_s)}) into e^{i(u − φ_k)}.
    centre: Complex<f64>,
    /// On the inner race: u also turns with −θ_s.
    pub inner: bool,
}

/// Where a spall's window is for the balls at one shaft angle, as [`super::Angles`]
/// carries it: e^{i(u − φ_k)}, the same for every ball, now and at the angle that decides
/// which balls are over it (see [`super::Angles::with_spall_window`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct SpallPhase {
    pub now: Complex<f64>,
    pub window: Complex<f64>,
}

impl SpallShape {
    /// The spall's shape, or `None` when it has no depth (then nothing is computed for it).
    pub(crate) fn new(p: &BearingParams, spall: &Spall, inner: bool, cage_ratio: f64) -> Option<Self> {
        if spall.depth == 0.0 {
            return None;
        }
        let (sin, cos) = libm::sincos(spall.position);
        let half_width = 0.5 * spall.width;
        Some(Self {
            depth: spall.depth,
            scale: std::f64::consts::PI / spall.width,
            half_width,
            cos_half_width: libm::cos(half_width),
            lane: spall.row - 1,
            rate: if inner { cage_ratio - 1.0 } else { cage_ratio },
            offset: p.psi_0 - spall.position - if inner { p.theta0_s } else { 0.0 },
            rectangular: p.spall_profile == SpallProfile::Rectangular,
            centre: Complex::new(cos, -sin),
            inner,
        })
    }

    /// e^{i(u − φ_k)} given e^{iψ_c} and e^{iθ_s}.
    #[inline]
    pub(crate) fn phase(&self, cage: Complex<f64>, shaft: Complex<f64>) -> Complex<f64> {
        let relative = if self.inner { cage * shaft.conj() } else { cage };
        relative * self.centre
    }

    /// For the ball at offset e^{iφ_k} within the cage: `None` when it is not over the
    /// spall, else the depth d(u) (m) and its rate dd/dθ_s (m/rad).
    #[inline]
    pub(crate) fn under_ball(&self, phase: &SpallPhase, offset: Complex<f64>) -> Option<(f64, f64)> {
        if (phase.window * offset).re <= self.cos_half_width {
            return None;
        }
        if self.rectangular {
            return Some((self.depth, 0.0));
        }
        let now = phase.now * offset;
        let x = self.scale * libm::atan2(now.im, now.re);
        let (sin, cos) = libm::sincos(x);
        Some((self.depth * cos, -self.depth * self.scale * sin * self.rate))
    }

    /// How far θ_s must turn, in the direction `forward` (increasing) or not, beyond
    /// `beyond` (rad, ≥ 0), until a ball of the row reaches an edge of the window, with
    /// the cage angle ψ_c at `theta_s` as `ψ0 + ratio·(θ_s − θ0_s)`.
    pub(crate) fn next_edge(
        &self,
        p: &BearingParams,
        cage_ratio: f64,
        theta_s: f64,
        forward: bool,
        beyond: f64,
    ) -> f64 {
        use std::f64::consts::{PI, TAU};
        let n_b = p.n_b;
        // u − φ_k at θ_s, unwrapped; the rate of u per radian that θ_s turns, signed.
        let base =
            self.offset + cage_ratio * (theta_s - p.theta0_s) - if self.inner { theta_s - p.theta0_s } else { 0.0 };
        let rate = if forward { self.rate } else { -self.rate };
        let period = TAU / rate.abs();
        let mut next = f64::INFINITY;
        for j in 0..n_b {
            let k = 2 * j + self.lane;
            let u = base + PI * k as f64 / n_b as f64;
            for edge in [-self.half_width, self.half_width] {
                // The angle u must still travel to reach this edge, in (0, 2π].
                let travel = if rate > 0.0 { (edge - u).rem_euclid(TAU) } else { (u - edge).rem_euclid(TAU) };
                let mut turn = travel / rate.abs();
                while turn <= beyond {
                    turn += period;
                }
                next = next.min(turn);
            }
        }
        next
    }
}

impl SpallShape {
    /// Whether the depth jumps at the window's edges (the rectangular profile).
    pub(crate) fn is_rectangular(&self) -> bool {
        self.rectangular
    }

    /// A smooth function of θ_s with a simple zero exactly where a ball of the row reaches
    /// edge `side` (0: u = −Δφ/2, 1: u = +Δφ/2) of the window:
    /// sin(N_b·(u_0 − edge)/2), with u_0 the angle of the row's first ball. The balls are
    /// 2π/N_b apart, so one of them is at the edge exactly when N_b·(u_0 − edge) is a
    /// multiple of 2π.
    pub(crate) fn edge_indicator(&self, p: &BearingParams, cage_ratio: f64, theta_s: f64, side: usize) -> f64 {
        use std::f64::consts::PI;
        let n_b = p.n_b as f64;
        let turned = theta_s - p.theta0_s;
        let u0 =
            self.offset + cage_ratio * turned - if self.inner { turned } else { 0.0 } + PI * self.lane as f64 / n_b;
        let edge = if side == 0 { -self.half_width } else { self.half_width };
        libm::sin(0.5 * n_b * (u0 - edge))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    fn wrap(x: f64) -> f64 {
        let w = x.rem_euclid(TAU);
        if w > PI {
            w - TAU
        } else {
            w
        }
    }

    /// u of ball k at θ_s, from the definition (docs/model.md §3, Spalls).
    fn u_of(p: &BearingParams, spall: &Spall, inner: bool, ratio: f64, k: usize, theta: f64) -> f64 {
        let psi = p.psi_0 + ratio * (theta - p.theta0_s) + PI * k as f64 / p.n_b as f64;
        wrap(psi - spall.position - if inner { theta } else { 0.0 })
    }

    #[test]
    fn the_depth_follows_the_profile_on_both_races() {
        let ratio = 0.398580122;
        for profile in [SpallProfile::HalfSine, SpallProfile::Rectangular] {
            for inner in [false, true] {
                let spall = Spall { depth: 20e-6, width: 0.3, position: 1.1, row: 2 };
                let p = BearingParams { spall_profile: profile, psi_0: 0.2, theta0_s: -0.4, ..Default::default() };
                let shape = SpallShape::new(&p, &spall, inner, ratio).unwrap();
                for step in 0..4000 {
                    let theta = -0.4 + step as f64 * 0.01;
                    let cage = p.psi_0 + ratio * (theta - p.theta0_s);
                    let phase =
                        shape.phase(Complex::new(cage.cos(), cage.sin()), Complex::new(theta.cos(), theta.sin()));
                    let phase = SpallPhase { now: phase, window: phase };
                    for k in [1, 3, 5] {
                        let phi = PI * k as f64 / p.n_b as f64;
                        let u = u_of(&p, &spall, inner, ratio, k, theta);
                        let got = shape.under_ball(&phase, Complex::new(phi.cos(), phi.sin()));
                        if (u.abs() - 0.15).abs() < 1e-9 {
                            continue;
                        }
                        let want = (u.abs() < 0.15).then(|| match profile {
                            SpallProfile::HalfSine => 20e-6 * (PI * u / 0.3).cos(),
                            SpallProfile::Rectangular => 20e-6,
                        });
                        match (got, want) {
                            (None, None) => {}
                            (Some((d, _)), Some(w)) => assert!((d - w).abs() < 1e-18, "{d} vs {w}"),
                            _ => panic!("{profile:?} inner {inner} θ {theta} k {k}: {got:?} vs {want:?}"),
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn the_rate_is_the_derivative_of_the_half_sine() {
        let ratio = 0.398580122;
        let spall = Spall { depth: 20e-6, width: 0.3, position: 0.0, row: 1 };
        for inner in [false, true] {
            let p = BearingParams::default();
            let shape = SpallShape::new(&p, &spall, inner, ratio).unwrap();
            let depth_at = |theta: f64| {
                let cage = ratio * theta;
                let phase = shape.phase(Complex::new(cage.cos(), cage.sin()), Complex::new(theta.cos(), theta.sin()));
                shape.under_ball(&SpallPhase { now: phase, window: phase }, Complex::new(1.0, 0.0))
            };
            // Ball 0 passes u = 0.07 at θ_s = 0.07/rate.
            let theta = 0.07 / shape.rate;
            let h = 1e-7;
            let (_, rate) = depth_at(theta).unwrap();
            let fd = (depth_at(theta + h).unwrap().0 - depth_at(theta - h).unwrap().0) / (2.0 * h);
            assert!((rate - fd).abs() < 1e-9 * rate.abs(), "{rate} vs {fd}");
        }
    }

    #[test]
    fn next_edge_finds_every_window_edge_in_order() {
        let ratio = 0.398580122;
        let spall = Spall { depth: 1e-6, width: 0.2, position: -0.5, row: 2 };
        for inner in [false, true] {
            for forward in [true, false] {
                let p = BearingParams { psi_0: 0.3, theta0_s: 0.1, ..Default::default() };
                let shape = SpallShape::new(&p, &spall, inner, ratio).unwrap();
                // Scan θ_s finely; every change of membership must be where next_edge said.
                let inside =
                    |theta: f64| (0..p.n_b).any(|j| u_of(&p, &spall, inner, ratio, 2 * j + 1, theta).abs() < 0.1);
                let sign = if forward { 1.0 } else { -1.0 };
                let mut theta = 0.1;
                for _ in 0..30 {
                    let turn = shape.next_edge(&p, ratio, theta, forward, 1e-9);
                    assert!(turn > 0.0 && turn < TAU / (ratio - 1.0).abs());
                    let edge = theta + sign * turn;
                    let (before, after) = (inside(edge - sign * 1e-9), inside(edge + sign * 1e-9));
                    assert_ne!(before, after, "inner {inner} forward {forward}: no edge at {edge}");
                    // Nothing changes between here and there.
                    let n = 50;
                    let start = inside(theta + sign * 1e-9);
                    for i in 1..n {
                        let x = theta + sign * turn * i as f64 / n as f64;
                        assert_eq!(inside(x), start, "an edge before {edge} at {x}");
                    }
                    theta = edge;
                }
            }
        }
    }
}
