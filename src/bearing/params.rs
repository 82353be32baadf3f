//! Bearing parameters (docs/model.md §4, the paper's Table 2 for BRF30) and their validation.
//!
//! The struct, its defaults, its access by name and its ranges are generated from the
//! variable table, modelDescription/variables.toml: a parameter is declared there once.

use std::fmt;

/// Largest number of balls per row the model accepts: the table's maximum of `N_b`
/// (a test holds them equal). The contact sweep's buffers are sized by it.
pub const MAX_BALLS_PER_ROW: usize = 256;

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
    /// No spall: the table's defaults (a 0.05 rad wide one at the top of row 1 once it
    /// is given a depth).
    fn default() -> Self {
        BearingParams::default().spall_or
    }
}

/// A parameter's field type, read and written as the number the variable table holds.
pub trait ParamValue: Copy {
    fn from_number(x: f64) -> Self;
    fn to_number(self) -> f64;
}

impl ParamValue for f64 {
    #[inline]
    fn from_number(x: f64) -> Self {
        x
    }
    #[inline]
    fn to_number(self) -> f64 {
        self
    }
}

impl ParamValue for usize {
    /// Truncated (negative and NaN to 0); the range check judges the number.
    fn from_number(x: f64) -> Self {
        x as usize
    }
    fn to_number(self) -> f64 {
        self as f64
    }
}

impl ParamValue for DampingLaw {
    /// An unknown code gives the tangent law, the default.
    fn from_number(x: f64) -> Self {
        DampingLaw::from_code(x as i32).unwrap_or(DampingLaw::Tangent)
    }
    fn to_number(self) -> f64 {
        self.code() as f64
    }
}

impl ParamValue for SpallProfile {
    /// An unknown code gives the half-sine, the default.
    fn from_number(x: f64) -> Self {
        SpallProfile::from_code(x as i32).unwrap_or(SpallProfile::HalfSine)
    }
    fn to_number(self) -> f64 {
        self.code() as f64
    }
}

// The struct `BearingParams`, its `Default` (Table 2 of the paper, BRF30, no defects,
// e = 0), `get`, `set` and `check_ranges`, generated from the variable table.
include!(concat!(env!("OUT_DIR"), "/bearing_params.rs"));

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

/// `Ok` when `value` is finite and in [min, max], else the error that names it.
fn check_range(value: f64, min: f64, max: f64, name: &'static str, allowed: &'static str) -> Result<(), BearingError> {
    check((min..=max).contains(&value), name, value, allowed)
}

impl BearingParams {
    /// Unloaded centre distance A = r_ir + r_or − D_b (eq. 3), m.
    pub fn centre_distance(&self) -> f64 {
        (self.f_ir + self.f_or - 1.0) * self.d_b
    }

    /// Rejects every impossible value, naming the field, the value and the allowed range.
    pub fn validate(&self) -> Result<(), BearingError> {
        self.check_ranges()?;
        // What the table's ranges cannot say: bounds that depend on other parameters.
        let p = self;
        let a = p.centre_distance();
        check(p.p_n.abs() <= 0.2 * a, "P_n", p.p_n, "at most 0.2*A in magnitude, A = (f_ir + f_or - 1)*D_b")?;
        check(p.p_irw <= 0.05 * a, "P_irw", p.p_irw, "at most 0.05*A, A = (f_ir + f_or - 1)*D_b")?;
        check(p.p_orw <= 0.05 * a, "P_orw", p.p_orw, "at most 0.05*A, A = (f_ir + f_or - 1)*D_b")?;
        for (s, name) in [(p.spall_or, "spall_or_depth"), (p.spall_ir, "spall_ir_depth")] {
            check(s.depth <= 0.5 * p.d_b, name, s.depth, "at most the ball radius D_b/2")?;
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
    fn the_ball_buffers_hold_the_most_balls_the_table_allows() {
        let most = BearingParams { n_b: MAX_BALLS_PER_ROW, ..Default::default() };
        most.validate().unwrap();
        let more = BearingParams { n_b: MAX_BALLS_PER_ROW + 1, ..Default::default() };
        assert!(more.validate().is_err());
    }

    #[test]
    fn bounds_between_parameters_are_checked() {
        let a = BearingParams::default().centre_distance();
        let cases: [(&str, BearingParams); 4] = [
            ("P_n", BearingParams { d_b: 1e-3, p_n: -0.3 * a * 1e-3 / 9.525e-3, ..Default::default() }),
            ("P_irw", BearingParams { p_irw: 0.051 * a, ..Default::default() }),
            ("P_orw", BearingParams { d_b: 1e-3, p_orw: 0.004, ..Default::default() }),
            (
                "spall_or_depth",
                BearingParams {
                    d_b: 2e-3,
                    spall_or: Spall { depth: 1.5e-3, ..Spall::default() },
                    ..Default::default()
                },
            ),
        ];
        for (name, p) in cases {
            let e = p.validate().expect_err(name).to_string();
            assert!(e.starts_with(name) && e.contains("at most"), "{e}");
        }
    }

    #[test]
    fn preload_is_physical() {
        let p = BearingParams { p_n: -10e-6, ..Default::default() };
        p.validate().unwrap();
    }
}
