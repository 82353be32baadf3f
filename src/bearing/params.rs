//! Bearing parameters (docs/model.md §4, the paper's Table 2 for BRF30) and their validation.

use std::fmt;

/// Largest number of balls per row the model accepts.
pub const MAX_BALLS_PER_ROW: usize = 256;
/// Largest number of waviness lobes the model accepts.
pub const MAX_LOBES: usize = 1000;
/// Deepest spall the model accepts (m); it may also not exceed the ball radius.
pub const MAX_SPALL_DEPTH: f64 = 0.005;
/// Narrowest spall the model accepts (rad): the half-sine divides by the width.
pub const MIN_SPALL_WIDTH: f64 = 1e-6;

/// How the damping coefficients c_x, c_y, c_z are derived from the stiffness (eq. 22).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DampingLaw {
    /// C = σ·diag(∂F_b/∂q): the tangent ("linearized") stiffness of Lim & Singh. The default.
    Tangent,
    /// C = σ·k_secant, the literal eq. 16–19, regularised as in docs/model.md §3.
    Secant,
}

impl DampingLaw {
    /// The integer code used by the FMU parameter `damping_law`.
    pub fn code(self) -> i32 {
        match self {
            DampingLaw::Tangent => 0,
            DampingLaw::Secant => 1,
        }
    }

    /// The law for an FMU integer code, if there is one.
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            0 => Some(DampingLaw::Tangent),
            1 => Some(DampingLaw::Secant),
            _ => None,
        }
    }
}

/// The depth profile of a spall across its width (docs/model.md §3, Spalls).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpallProfile {
    /// d(u) = h·cos(π·u/Δφ) inside the window: the default.
    HalfSine,
    /// d(u) = h inside the window: a step at each edge.
    Rectangular,
}

impl SpallProfile {
    /// The integer code used by the FMU parameter `spall_profile`.
    pub fn code(self) -> i32 {
        match self {
            SpallProfile::HalfSine => 0,
            SpallProfile::Rectangular => 1,
        }
    }

    /// The profile for an FMU integer code, if there is one.
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            0 => Some(SpallProfile::HalfSine),
            1 => Some(SpallProfile::Rectangular),
            _ => None,
        }
    }
}

/// A localized defect on one raceway: where a ball of its row is over it, the ball's
/// A0 is smaller by the depth profile (docs/model.md §3, Spalls).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spall {
    /// Depth h (m); 0 is no spall.
    pub depth: f64,
    /// Angular width Δφ (rad).
    pub width: f64,
    /// Centre φ (rad), measured like ψ from the +y axis: fixed in space on the outer
    /// race; on the inner one relative to the shaft, at the azimuth θ_s + φ.
    pub position: f64,
    /// The row whose balls pass over it, 1 or 2.
    pub row: usize,
}

impl Default for Spall {
    /// No spall; a 0.05 rad wide one at the top of row 1 once it is given a depth.
    fn default() -> Self {
        Self { depth: 0.0, width: 0.05, position: 0.0, row: 1 }
    }
}

/// Geometry, mass, contact and defect parameters, all SI.
#[derive(Clone, Debug, PartialEq)]
pub struct BearingParams {
    /// Ball diameter D_b (m).
    pub d_b: f64,
    /// Inner groove curvature factor f_ir = r_ir / D_b.
    pub f_ir: f64,
    /// Outer raceway curvature factor f_or = r_or / D_b.
    pub f_or: f64,
    /// Unloaded contact angle α0 (rad).
    pub alpha_0: f64,
    /// Balls per row N_b.
    pub n_b: usize,
    /// Rotor mass M = m_s + m_ir (kg).
    pub mass: f64,
    /// Hertz load–deflection factor K (N/m^1.5), eq. 7.
    pub k_contact: f64,
    /// Damping proportionality constant σ (s), eq. 22.
    pub sigma: f64,
    /// Mass eccentricity e (m), eq. 23.
    pub e: f64,
    /// Gravity along +y (m/s²).
    pub g: f64,
    /// Normal internal clearance P_n (m); negative is preload.
    pub p_n: f64,
    /// Inner race waviness amplitude P_irw (m).
    pub p_irw: f64,
    /// Inner race waviness lobes N_irw.
    pub n_irw: usize,
    /// Inner race waviness phase θ0_irw (rad).
    pub theta0_irw: f64,
    /// Outer race waviness amplitude P_orw (m).
    pub p_orw: f64,
    /// Outer race waviness lobes N_orw.
    pub n_orw: usize,
    /// Outer race waviness phase θ0_orw (rad).
    pub theta0_orw: f64,
    /// Azimuth of ball 0 of row 1, ψ0 (rad).
    pub psi_0: f64,
    /// Initial shaft angle θ0_s (rad).
    pub theta0_s: f64,
    /// Damping law (docs/model.md §6).
    pub damping_law: DampingLaw,
    /// Spall on the outer race (fixed in space).
    pub spall_or: Spall,
    /// Spall on the inner race (turning with the shaft).
    pub spall_ir: Spall,
    /// Depth profile of both spalls.
    pub spall_profile: SpallProfile,
}

impl Default for BearingParams {
    /// Table 2 of the paper (BRF30) in SI units, no defects, e = 0.
    fn default() -> Self {
        Self {
            d_b: 9.525e-3,
            f_ir: 0.52,
            f_or: 2.965,
            alpha_0: 0.221831,
            n_b: 11,
            mass: 2.0,
            k_contact: 5.92795e9,
            sigma: 0.0025,
            e: 0.0,
            g: 9.81,
            p_n: 0.0,
            p_irw: 0.0,
            n_irw: 0,
            theta0_irw: 0.0,
            p_orw: 0.0,
            n_orw: 0,
            theta0_orw: 0.0,
            psi_0: 0.0,
            theta0_s: 0.0,
            damping_law: DampingLaw::Tangent,
            spall_or: Spall::default(),
            spall_ir: Spall::default(),
            spall_profile: SpallProfile::HalfSine,
        }
    }
}

/// Every way the bearing model can refuse or fail; each names what went wrong.
#[derive(Clone, Debug, PartialEq)]
pub enum BearingError {
    /// A parameter or input outside its allowed range.
    InvalidValue { name: &'static str, value: f64, allowed: &'static str },
    /// Newton's method found no static equilibrium.
    EquilibriumNotFound { iterations: usize, residual: f64 },
}

impl fmt::Display for BearingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BearingError::InvalidValue { name, value, allowed } => {
                write!(f, "{name} = {value:e} is not allowed: {name} must be {allowed}")
            }
            BearingError::EquilibriumNotFound { iterations, residual } => write!(
                f,
                "no static equilibrium found after {iterations} Newton iterations \
                 (residual {residual:e} N)"
            ),
        }
    }
}

impl std::error::Error for BearingError {}

/// `Ok` when `ok` holds, else the error that names the field.
pub(crate) fn check(ok: bool, name: &'static str, value: f64, allowed: &'static str) -> Result<(), BearingError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(BearingError::InvalidValue { name, value, allowed })
    }
}

impl BearingParams {
    /// Unloaded centre distance A = r_ir + r_or − D_b (eq. 3), m.
    pub fn centre_distance(&self) -> f64 {
        (self.f_ir + self.f_or - 1.0) * self.d_b
    }

    /// The parameter called `name` in the FMUs' variable tables (docs/model.md §3), as
    /// a number (the integers and the damping law's code too); `None` for another name.
    pub fn get(&self, name: &str) -> Option<f64> {
        let p = self;
        Some(match name {
            "D_b" => p.d_b,
            "f_ir" => p.f_ir,
            "f_or" => p.f_or,
            "alpha_0" => p.alpha_0,
            "N_b" => p.n_b as f64,
            "M" => p.mass,
            "K" => p.k_contact,
            "sigma" => p.sigma,
            "e" => p.e,
            "g" => p.g,
            "P_n" => p.p_n,
            "P_irw" => p.p_irw,
            "N_irw" => p.n_irw as f64,
            "theta0_irw" => p.theta0_irw,
            "P_orw" => p.p_orw,
            "N_orw" => p.n_orw as f64,
            "theta0_orw" => p.theta0_orw,
            "psi_0" => p.psi_0,
            "theta0_s" => p.theta0_s,
            "damping_law" => p.damping_law.code() as f64,
            "spall_or_depth" => p.spall_or.depth,
            "spall_or_width" => p.spall_or.width,
            "spall_or_position" => p.spall_or.position,
            "spall_or_row" => p.spall_or.row as f64,
            "spall_ir_depth" => p.spall_ir.depth,
            "spall_ir_width" => p.spall_ir.width,
            "spall_ir_position" => p.spall_ir.position,
            "spall_ir_row" => p.spall_ir.row as f64,
            "spall_profile" => p.spall_profile.code() as f64,
            _ => return None,
        })
    }

    /// Sets the parameter called `name` (see [`BearingParams::get`]); `false` for another
    /// name. Integers are truncated; an unknown damping-law code leaves the tangent law.
    /// [`BearingParams::validate`] judges the result.
    pub fn set(&mut self, name: &str, value: f64) -> bool {
        let p = self;
        let count = value as usize;
        match name {
            "D_b" => p.d_b = value,
            "f_ir" => p.f_ir = value,
            "f_or" => p.f_or = value,
            "alpha_0" => p.alpha_0 = value,
            "N_b" => p.n_b = count,
            "M" => p.mass = value,
            "K" => p.k_contact = value,
            "sigma" => p.sigma = value,
            "e" => p.e = value,
            "g" => p.g = value,
            "P_n" => p.p_n = value,
            "P_irw" => p.p_irw = value,
            "N_irw" => p.n_irw = count,
            "theta0_irw" => p.theta0_irw = value,
            "P_orw" => p.p_orw = value,
            "N_orw" => p.n_orw = count,
            "theta0_orw" => p.theta0_orw = value,
            "psi_0" => p.psi_0 = value,
            "theta0_s" => p.theta0_s = value,
            "damping_law" => p.damping_law = DampingLaw::from_code(value as i32).unwrap_or(DampingLaw::Tangent),
            "spall_or_depth" => p.spall_or.depth = value,
            "spall_or_width" => p.spall_or.width = value,
            "spall_or_position" => p.spall_or.position = value,
            "spall_or_row" => p.spall_or.row = count,
            "spall_ir_depth" => p.spall_ir.depth = value,
            "spall_ir_width" => p.spall_ir.width = value,
            "spall_ir_position" => p.spall_ir.position = value,
            "spall_ir_row" => p.spall_ir.row = count,
            "spall_profile" => {
                p.spall_profile = SpallProfile::from_code(value as i32).unwrap_or(SpallProfile::HalfSine)
            }
            _ => return false,
        }
        true
    }

    /// Rejects every impossible value, naming the field, the value and the allowed range.
    pub fn validate(&self) -> Result<(), BearingError> {
        let p = self;
        check((1e-6..=1.0).contains(&p.d_b), "D_b", p.d_b, "in [1e-6, 1] m")?;
        check((0.501..=10.0).contains(&p.f_ir), "f_ir", p.f_ir, "in [0.501, 10]")?;
        check((0.501..=100.0).contains(&p.f_or), "f_or", p.f_or, "in [0.501, 100]")?;
        check((1e-6..=1.57).contains(&p.alpha_0), "alpha_0", p.alpha_0, "in [1e-6, 1.57] rad")?;
        let n_b = p.n_b as f64;
        check((1..=MAX_BALLS_PER_ROW).contains(&p.n_b), "N_b", n_b, "an integer in [1, 256]")?;
        check((1e-6..=1e6).contains(&p.mass), "M", p.mass, "in [1e-6, 1e6] kg")?;
        check((1.0..=1e15).contains(&p.k_contact), "K", p.k_contact, "in [1, 1e15] N/m^1.5")?;
        check((0.0..=1.0).contains(&p.sigma), "sigma", p.sigma, "in [0, 1] s")?;
        check((0.0..=1.0).contains(&p.e), "e", p.e, "in [0, 1] m")?;
        check((-1000.0..=1000.0).contains(&p.g), "g", p.g, "in [-1000, 1000] m/s2")?;
        let a = p.centre_distance();
        check(
            p.p_n.abs() <= 0.02 && p.p_n.abs() <= 0.2 * a,
            "P_n",
            p.p_n,
            "in [-0.02, 0.02] m with |P_n| <= 0.2*A, A = (f_ir + f_or - 1)*D_b",
        )?;
        check(
            (0.0..=0.005).contains(&p.p_irw) && p.p_irw <= 0.05 * a,
            "P_irw",
            p.p_irw,
            "in [0, 0.005] m and at most 0.05*A",
        )?;
        check(
            (0.0..=0.005).contains(&p.p_orw) && p.p_orw <= 0.05 * a,
            "P_orw",
            p.p_orw,
            "in [0, 0.005] m and at most 0.05*A",
        )?;
        check(p.n_irw <= MAX_LOBES, "N_irw", p.n_irw as f64, "an integer in [0, 1000]")?;
        check(p.n_orw <= MAX_LOBES, "N_orw", p.n_orw as f64, "an integer in [0, 1000]")?;
        for (name, value) in
            [("theta0_irw", p.theta0_irw), ("theta0_orw", p.theta0_orw), ("psi_0", p.psi_0), ("theta0_s", p.theta0_s)]
        {
            check((-1e6..=1e6).contains(&value), name, value, "in [-1e6, 1e6] rad")?;
        }
        let names = [
            ("spall_or_depth", "spall_or_width", "spall_or_position", "spall_or_row"),
            ("spall_ir_depth", "spall_ir_width", "spall_ir_position", "spall_ir_row"),
        ];
        for (s, (depth, width, position, row)) in [p.spall_or, p.spall_ir].iter().zip(names) {
            check(
                s.depth >= 0.0 && s.depth <= MAX_SPALL_DEPTH && s.depth <= 0.5 * p.d_b,
                depth,
                s.depth,
                "in [0, 0.005] m and at most the ball radius D_b/2",
            )?;
            check((MIN_SPALL_WIDTH..=std::f64::consts::PI).contains(&s.width), width, s.width, "in [1e-6, pi] rad")?;
            let turn = std::f64::consts::TAU;
            check((-turn..=turn).contains(&s.position), position, s.position, "in [-2*pi, 2*pi] rad")?;
            check(s.row == 1 || s.row == 2, row, s.row as f64, "1 or 2")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn table_2_defaults_are_valid() {
        BearingParams::default().validate().unwrap();
        let a = BearingParams::default().centre_distance();
        assert!((a - 23.669625e-3).abs() < 1e-12, "A = {a}");
    }

    #[test]
    fn every_bad_field_is_named() {
        let cases: Vec<(&str, Box<dyn Fn(&mut BearingParams)>)> = vec![
            ("D_b", Box::new(|p| p.d_b = 0.0)),
            ("D_b", Box::new(|p| p.d_b = f64::NAN)),
            ("f_ir", Box::new(|p| p.f_ir = 0.5)),
            ("alpha_0", Box::new(|p| p.alpha_0 = 0.0)),
            ("f_or", Box::new(|p| p.f_or = f64::INFINITY)),
            ("alpha_0", Box::new(|p| p.alpha_0 = FRAC_PI_2)),
            ("N_b", Box::new(|p| p.n_b = 0)),
            ("N_b", Box::new(|p| p.n_b = 257)),
            ("M", Box::new(|p| p.mass = -1.0)),
            ("K", Box::new(|p| p.k_contact = 0.0)),
            ("sigma", Box::new(|p| p.sigma = -1e-3)),
            ("e", Box::new(|p| p.e = f64::NEG_INFINITY)),
            ("P_n", Box::new(|p| p.p_n = 0.01)),
            ("P_irw", Box::new(|p| p.p_irw = -1e-6)),
            ("P_orw", Box::new(|p| p.p_orw = 1.0)),
            ("N_irw", Box::new(|p| p.n_irw = 1001)),
            ("psi_0", Box::new(|p| p.psi_0 = f64::NAN)),
            ("spall_or_depth", Box::new(|p| p.spall_or.depth = -1e-9)),
            ("spall_ir_depth", Box::new(|p| (p.d_b, p.spall_ir.depth) = (1e-3, 0.6e-3))),
            ("spall_or_width", Box::new(|p| p.spall_or.width = 0.0)),
            ("spall_ir_width", Box::new(|p| p.spall_ir.width = 3.2)),
            ("spall_or_position", Box::new(|p| p.spall_or.position = 7.0)),
            ("spall_ir_row", Box::new(|p| p.spall_ir.row = 3)),
            ("spall_or_row", Box::new(|p| p.spall_or.row = 0)),
        ];
        for (name, spoil) in cases {
            let mut p = BearingParams::default();
            spoil(&mut p);
            match p.validate() {
                Err(e @ BearingError::InvalidValue { .. }) => {
                    let msg = e.to_string();
                    assert!(msg.starts_with(name), "{msg} should name {name}");
                    assert!(msg.contains("must be"), "{msg} should give the range");
                }
                other => panic!("{name}: expected an error, got {other:?}"),
            }
        }
    }

    #[test]
    fn every_parameter_reads_back_what_was_set_by_name() {
        let names = [
            "D_b",
            "f_ir",
            "f_or",
            "alpha_0",
            "N_b",
            "M",
            "K",
            "sigma",
            "e",
            "g",
            "P_n",
            "P_irw",
            "N_irw",
            "theta0_irw",
            "P_orw",
            "N_orw",
            "theta0_orw",
            "psi_0",
            "theta0_s",
            "damping_law",
            "spall_or_depth",
            "spall_or_width",
            "spall_or_position",
            "spall_or_row",
            "spall_ir_depth",
            "spall_ir_width",
            "spall_ir_position",
            "spall_ir_row",
            "spall_profile",
        ];
        for (i, name) in names.iter().enumerate() {
            let mut p = BearingParams::default();
            let value = match *name {
                "damping_law" | "spall_profile" => 1.0,
                "spall_or_row" | "spall_ir_row" => 2.0,
                _ => 3.0 + i as f64,
            };
            assert!(p.set(name, value), "{name}");
            assert_eq!(p.get(name), Some(value), "{name}");
            assert_ne!(p, BearingParams::default(), "{name} changed nothing");
        }
        assert!(!BearingParams::default().set("omega_s", 1.0));
        assert_eq!(BearingParams::default().get("omega_s"), None);
    }

    #[test]
    fn preload_is_physical() {
        let p = BearingParams { p_n: -10e-6, ..Default::default() };
        p.validate().unwrap();
    }
}
