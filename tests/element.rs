//! The force element, sabb_element.fmu, through its C ABI: it is sabb.fmu's bearing
//! (same forces on the same trajectory), its directional derivatives are the true
//! partial derivatives, its model structure declares the real dependencies, and it
//! refuses what it must, as sabb.fmu does.

mod abi;

use abi::*;
use fmi_sys::fmi2::*;
use nalgebra::Vector3;
use sabb::bearing::{Bearing, BearingParams};

const INPUTS: [&str; 7] = ["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z", "omega_s"];
const FT: [&str; 3] = ["Ft_x", "Ft_y", "Ft_z"];
const FB: [&str; 3] = ["Fb_x", "Fb_y", "Fb_z"];

/// A small deterministic generator for the random states (xorshift64*).
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * x
    }
}

fn initialized_element(parameters: &[(&str, f64)]) -> Fmu {
    let f = Fmu::element("element");
    assert_eq!(f.set(parameters), OK, "{}", f.last_message());
    f.initialize();
    f
}

fn set_inputs(f: &Fmu, u: &[f64; 7]) {
    let pairs: Vec<(&str, f64)> = INPUTS.iter().copied().zip(u.iter().copied()).collect();
    assert_eq!(f.set(&pairs), OK, "{}", f.last_message());
}

fn get(f: &Fmu, names: &[&str]) -> Vec<f64> {
    let (status, values) = f.get(names);
    assert_eq!(status, OK, "{}", f.last_message());
    values
}

/// ∂(unknowns)/∂(input k) through fmi2GetDirectionalDerivative, one column a call.
fn directional_columns(f: &Fmu, unknowns: &[&str]) -> Vec<Vec<f64>> {
    let unknown: Vec<u32> = unknowns.iter().map(|n| f.model.vr(n)).collect();
    (0..7)
        .map(|k| {
            let known = f.model.vr(INPUTS[k]);
            let mut out = vec![f64::NAN; unknown.len()];
            let status = unsafe {
                (f.api.fmi2GetDirectionalDerivative)(
                    f.c,
                    unknown.as_ptr(),
                    unknown.len(),
                    &known,
                    1,
                    &1.0,
                    out.as_mut_ptr(),
                )
            };
            assert_eq!(status, OK, "{}", f.last_message());
            out
        })
        .collect()
}

#[test]
fn fed_a_sabb_trajectory_the_element_returns_sabbs_forces_at_every_point() {
    for sigma in [0.0025, 2.5e-5] {
        let shaft = Fmu::new("shaft");
        let case = [("F_y", 2000.0), ("F_z", 40.0), ("omega_s", 50.0), ("e", 0.02), ("sigma", sigma)];
        assert_eq!(shaft.set(&case), OK);
        shaft.initialize();
        let element = initialized_element(&[("sigma", sigma)]);
        let h = 1e-3;
        let mut worst: f64 = 0.0;
        for n in 0..=300 {
            let s = get(&shaft, &["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z", "Fb_x", "Fb_y", "Fb_z"]);
            let ft = get(&shaft, &FT);
            let theta = get(&shaft, &["theta_s"])[0];
            set_inputs(&element, &[s[0], s[1], s[2], s[3], s[4], s[5], 50.0]);
            let e = get(&element, &["Fb_x", "Fb_y", "Fb_z", "Ft_x", "Ft_y", "Ft_z", "theta_s"]);
            let scale = s[6..9].iter().map(|x| x.abs()).fold(0.0, f64::max);
            for k in 0..3 {
                worst = worst.max((e[k] - s[6 + k]).abs() / scale).max((e[3 + k] - ft[k]).abs() / scale);
            }
            assert!((e[6] - theta).abs() <= 1e-9 * theta.abs().max(1.0), "theta_s {} vs {theta}", e[6]);
            if n < 300 {
                assert_eq!(shaft.step(n as f64 * h, h), OK);
                assert_eq!(element.step(n as f64 * h, h), OK);
            }
        }
        println!("sigma = {sigma}: Fb and Ft equal sabb's to {worst:.1e} relative at 301 communication points");
        assert!(worst <= 1e-9, "sigma = {sigma}: the element's forces differ from sabb's by {worst:e} relative");
    }
}

/// A state of the given kind: (parameters, inputs, distance of the nearest ball to its
/// contact switch in m).
fn random_state(rng: &mut Rng, kind: usize) -> (BearingParams, [f64; 7], f64) {
    let mut p = BearingParams { sigma: rng.uniform(2.5e-5, 0.0025), ..BearingParams::default() };
    let mut u = [
        rng.uniform(-10e-6, 10e-6),
        rng.uniform(0.0, 40e-6),
        rng.uniform(-40e-6, 40e-6),
        rng.uniform(-1e-2, 1e-2),
        rng.uniform(-1e-2, 1e-2),
        rng.uniform(-1e-2, 1e-2),
        rng.uniform(0.0, 100.0),
    ];
    let theta = 0.0;
    match kind {
        // Out of contact: clearance larger than the displacement.
        1 => {
            p.p_n = 40e-6;
            for x in &mut u[..3] {
                *x *= 0.2;
            }
        }
        // Within 1e-9 m of a contact onset: along a random direction, the first contact
        // with 20 µm clearance, then ± up to 1e-9 m of the nearest ball's switch.
        2 => {
            p.p_n = 20e-6;
            let bearing = Bearing::new(p.clone());
            let direction = Vector3::new(u[0], u[1], u[2]).normalize();
            let loaded = |s: f64| bearing.contact_summary(&(direction * s), &bearing.angles(theta)).max_load > 0.0;
            let (mut lo, mut hi) = (0.0, 1e-3);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if loaded(mid) {
                    hi = mid
                } else {
                    lo = mid
                }
            }
            let q = direction * (hi + rng.uniform(-1e-9, 1e-9));
            u[..3].copy_from_slice(q.as_slice());
        }
        _ => {}
    }
    let bearing = Bearing::new(p.clone());
    let q = Vector3::new(u[0], u[1], u[2]);
    let mut excess = vec![0.0; bearing.ball_count()];
    bearing.contact_functions(&q, &bearing.angles(theta), &mut excess);
    let a = bearing.centre_distance();
    let gap = excess.iter().map(|e| (e / (2.0 * a)).abs()).fold(f64::INFINITY, f64::min);
    (p, u, gap)
}

/// Central difference of `names` in input k with Richardson extrapolation.
fn difference(f: &Fmu, u: &[f64; 7], k: usize, h: f64, names: &[&str]) -> Vec<f64> {
    let at = |dx: f64| {
        let mut v = *u;
        v[k] += dx;
        set_inputs(f, &v);
        get(f, names)
    };
    let d = |h: f64| -> Vec<f64> { at(h).iter().zip(at(-h)).map(|(p, m)| (p - m) / (2.0 * h)).collect() };
    let (coarse, fine) = (d(h), d(0.5 * h));
    coarse.iter().zip(fine).map(|(c, f)| (4.0 * f - c) / 3.0).collect()
}

#[test]
fn directional_derivatives_are_the_partial_derivatives_of_the_forces() {
    let mut rng = Rng(0x05AB_BE1E_3E27);
    let mut worst = [0.0f64; 3];
    let mut checked = [0usize; 3];
    for n in 0..120 {
        let kind = n % 3;
        let (p, u, gap) = random_state(&mut rng, kind);
        if kind == 2 {
            assert!(gap <= 1.01e-9, "the near-onset state is {gap:e} m from its switch");
        }
        let f = initialized_element(&[("sigma", p.sigma), ("P_n", p.p_n)]);
        set_inputs(&f, &u);
        let exact_ft = directional_columns(&f, &FT);
        let exact_fb = directional_columns(&f, &FB);
        let kt: Vec<f64> = get(&f, &["kt_xx", "kt_xy", "kt_xz", "kt_yx", "kt_yy", "kt_yz", "kt_zx", "kt_zy", "kt_zz"]);
        let ct: Vec<f64> = get(&f, &["ct_xx", "ct_yy", "ct_zz"]);
        let norm = exact_ft.iter().flatten().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
        let mut error: f64 = 0.0;
        for k in 0..6 {
            let h = if k < 3 { (1e-3 * gap).min(1e-10) } else { 1e-6 };
            let fd = difference(&f, &u, k, h, &FT);
            for i in 0..3 {
                error = error.max((exact_ft[k][i] - fd[i]).abs());
                // The outputs are the same matrix.
                let output = if k < 3 {
                    kt[3 * i + k]
                } else if i == k - 3 {
                    ct[i]
                } else {
                    0.0
                };
                assert!((output - exact_ft[k][i]).abs() <= 1e-12 * norm, "output {output} vs {}", exact_ft[k][i]);
                if k >= 3 {
                    assert_eq!(exact_fb[k][i], 0.0, "Fb does not depend on v");
                }
            }
        }
        for i in 0..3 {
            assert_eq!(exact_ft[6][i], 0.0, "Ft does not depend on omega_s directly");
        }
        if kind == 1 {
            assert!(exact_ft.iter().flatten().all(|x| *x == 0.0), "out of contact every derivative is 0");
            checked[1] += 1;
            continue;
        }
        let relative = error / norm;
        worst[kind] = worst[kind].max(relative);
        checked[kind] += 1;
        assert!(relative <= 1e-6, "state {n} (kind {kind}, gap {gap:e} m): {relative:e} relative");
    }
    println!("states checked (in contact, out of contact, near onset): {checked:?}; worst relative error {worst:?}");
    assert!(checked.iter().all(|&c| c >= 40));
}

#[test]
fn model_structure_declares_the_real_dependencies() {
    // Perturb each input at a generic state: an output changes exactly where the
    // model description says it depends on that input.
    let md = sabb::fmi::variables::element::MODEL_DESCRIPTION;
    let f = initialized_element(&[("sigma", 1e-3)]);
    let u = [1e-6, 15e-6, 5e-6, 3e-3, -2e-3, 1e-3, 40.0];
    set_inputs(&f, &u);
    let outputs: Vec<&sabb::fmi::variables::VariableInfo> = f
        .model
        .variables
        .iter()
        .filter(|v| {
            v.causality == sabb::fmi::variables::Causality::Output && v.kind == sabb::fmi::variables::Kind::Real
        })
        .collect();
    let names: Vec<&str> = outputs.iter().map(|v| v.name).collect();
    let base = get(&f, &names);
    for (k, input) in INPUTS.iter().enumerate() {
        let mut v = u;
        v[k] += if k < 3 { 1e-8 } else { 1e-3 };
        set_inputs(&f, &v);
        let moved = get(&f, &names);
        for (i, out) in outputs.iter().enumerate() {
            let index = f.model.variables.iter().position(|v| v.name == out.name).unwrap() + 1;
            let declarations = md.split("<Outputs>").nth(1).and_then(|rest| rest.split("</Outputs>").next()).unwrap();
            let line = declarations
                .lines()
                .find(|l| l.contains("<Unknown") && l.contains(&format!("index=\"{index}\"")))
                .unwrap();
            let declared = line
                .split("dependencies=\"")
                .nth(1)
                .map(|rest| rest.split('"').next().unwrap().split_whitespace().any(|d| d == (k + 1).to_string()))
                .expect("every output of the element declares its dependencies");
            let changed = moved[i] != base[i];
            assert_eq!(changed, declared, "{} on {input}: changed {changed}, declared {declared}", out.name);
        }
    }
}

#[test]
fn theta_s_advances_exactly_along_a_speed_ramp() {
    let f = initialized_element(&[("theta0_s", 0.25)]);
    set_inputs(&f, &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0]);
    let vr = f.model.vr("omega_s");
    assert_eq!(unsafe { (f.api.fmi2SetRealInputDerivatives)(f.c, &vr, 1, &1, &100.0) }, OK);
    assert_eq!(f.step(0.0, 0.1), OK);
    let v = get(&f, &["theta_s", "omega_s", "omega_c"]);
    assert_eq!(v[0], 0.25 + 10.0 * 0.1 + 0.5 * 100.0 * 0.1 * 0.1);
    assert_eq!(v[1], 20.0);
    let ratio = Bearing::new(BearingParams::default()).cage_ratio();
    assert!((v[2] - ratio * 20.0).abs() <= 1e-15 * 20.0);
}

#[test]
fn bad_inputs_and_calls_are_refused_naming_the_variable_and_state_is_kept() {
    let f = initialized_element(&[]);
    set_inputs(&f, &[1e-6, 10e-6, 0.0, 0.0, 0.0, 0.0, 50.0]);
    let before = get(&f, &FT);
    for (name, value) in [("delta_y", f64::NAN), ("v_x", f64::INFINITY), ("delta_z", 1.0), ("omega_s", -2e4)] {
        assert_eq!(f.set(&[(name, value)]), ERROR);
        let message = f.last_message();
        assert!(message.contains(name) && message.contains("must be"), "{message}");
        assert_eq!(f.reset(), OK);
        f.initialize();
        set_inputs(&f, &[1e-6, 10e-6, 0.0, 0.0, 0.0, 0.0, 50.0]);
        assert_eq!(get(&f, &FT), before);
    }
    // Parameters are fixed after initialization; the rotor's own parameters are not here.
    assert_eq!(f.set(&[("sigma", 1e-3)]), ERROR);
    assert!(f.last_message().contains("fixed parameter"), "{}", f.last_message());
    assert!(ELEMENT.variables.iter().all(|v| !["M", "e", "g", "solver"].contains(&v.name)));
    // A directional derivative with an output as known is refused.
    assert_eq!(f.reset(), OK);
    f.initialize();
    let (unknown, known) = (f.model.vr("Ft_x"), f.model.vr("Fb_y"));
    let mut out = 0.0;
    let status = unsafe { (f.api.fmi2GetDirectionalDerivative)(f.c, &unknown, 1, &known, 1, &1.0, &mut out) };
    assert_eq!(status, ERROR);
    assert!(f.last_message().contains("Fb_y") && f.last_message().contains("not an input"));
    // Null arrays with n > 0.
    assert_eq!(f.reset(), OK);
    f.initialize();
    let status = unsafe { (f.api.fmi2GetDirectionalDerivative)(f.c, std::ptr::null(), 1, &known, 1, &1.0, &mut out) };
    assert_eq!(status, ERROR);
    assert!(f.last_message().contains("NULL"), "{}", f.last_message());
}

#[test]
fn fmu_states_round_trip_through_bytes_and_foreign_blobs_are_refused() {
    let f = initialized_element(&[("sigma", 1e-3), ("N_b", 13.0)]);
    set_inputs(&f, &[1e-6, 10e-6, 2e-6, 1e-3, 0.0, 0.0, 50.0]);
    assert_eq!(f.step(0.0, 0.01), OK);
    let (status, state) = f.get_state();
    assert_eq!(status, OK);
    let bytes = f.serialize(state);
    let saved = get(&f, &["Ft_x", "Ft_y", "Ft_z", "theta_s", "kt_yy"]);
    assert_eq!(f.step(0.01, 0.01), OK);
    let after_one_step = get(&f, &["Ft_x", "Ft_y", "Ft_z", "theta_s", "kt_yy"]);
    // Restored in another instance from bytes, it continues identically.
    let g = Fmu::element("restored");
    let (status, restored) = g.deserialize(&bytes);
    assert_eq!(status, OK, "{}", g.last_message());
    assert_eq!(g.set_state(restored), OK);
    assert_eq!(get(&g, &["Ft_x", "Ft_y", "Ft_z", "theta_s", "kt_yy"]), saved);
    assert_eq!(g.step(0.01, 0.01), OK);
    assert_eq!(get(&g, &["Ft_x", "Ft_y", "Ft_z", "theta_s", "kt_yy"]), after_one_step);
    // A sabb state is not an element state, and a flipped byte is caught.
    let shaft = Fmu::new("shaft");
    shaft.initialize();
    let (_, shaft_state) = shaft.get_state();
    let (status, _) = g.deserialize(&shaft.serialize(shaft_state));
    assert_eq!(status, ERROR);
    assert!(g.last_message().contains("GUID"), "{}", g.last_message());
    let mut corrupted = bytes.clone();
    corrupted[bytes.len() / 2] ^= 1;
    let h = Fmu::element("corrupted");
    assert_eq!(h.deserialize(&corrupted).0, ERROR);
}

#[test]
fn instances_in_threads_give_the_serial_results() {
    let run = |seed: u64| {
        let mut rng = Rng(seed);
        let f = initialized_element(&[]);
        let mut out = Vec::new();
        for n in 0..200 {
            let u = [rng.uniform(-5e-6, 5e-6), rng.uniform(0.0, 30e-6), rng.uniform(-9e-6, 9e-6), 0.0, 1e-3, 0.0, 60.0];
            set_inputs(&f, &u);
            out.extend(get(&f, &FT));
            assert_eq!(f.step(n as f64 * 1e-4, 1e-4), OK);
        }
        out
    };
    let serial: Vec<_> = (1..5).map(run).collect();
    let threads: Vec<_> = (1..5).map(|s| std::thread::spawn(move || run(s))).collect();
    for (t, s) in threads.into_iter().zip(serial) {
        assert_eq!(t.join().unwrap(), s);
    }
}

#[test]
fn every_call_in_the_wrong_state_is_refused() {
    let f = Fmu::element("early");
    // Getters are not allowed before initialization, nor a step.
    let mut x = 0.0;
    assert_eq!(unsafe { (f.api.fmi2GetReal)(f.c, &f.model.vr("Ft_x"), 1, &mut x) }, ERROR);
    assert!(f.last_message().contains("Instantiated"), "{}", f.last_message());
    assert_eq!(f.reset(), OK);
    assert_eq!(f.step(0.0, 1e-3), ERROR);
    assert_eq!(f.reset(), OK);
    f.initialize();
    assert_eq!(f.step(0.0, -1.0), ERROR);
    assert!(f.last_message().contains("communicationStepSize"), "{}", f.last_message());
    assert_eq!(f.reset(), OK);
    f.initialize();
    assert_eq!(f.step(0.5, 1e-3), ERROR);
    assert!(f.last_message().contains("not the FMU's time"), "{}", f.last_message());
    let status: fmi2Status = unsafe { (f.api.fmi2Terminate)(f.c) };
    assert_eq!(status, ERROR, "terminate is not allowed in the error state");
    assert_eq!(f.reset(), OK);
}

/// The static equilibrium aid: `delta_static` is where the balls carry `F_static`, and it
/// is sabb.fmu's own starting point for the same load and mass (its load F plus M·g).
#[test]
fn delta_static_carries_the_static_load_and_is_sabbs_equilibrium() {
    let cases: [(&[(&str, f64)], [f64; 3]); 4] = [
        (&[], [0.0, 2000.0, 40.0]),
        (&[("P_n", 20e-6)], [0.0, 2000.0, 200.0]),
        (&[("P_irw", 2e-6), ("N_irw", 7.0), ("N_b", 13.0), ("theta0_s", 0.4)], [300.0, 8000.0, 1000.0]),
        (&[("sigma", 2.5e-5), ("P_n", -5e-6)], [-50.0, 200.0, -40.0]),
    ];
    for (parameters, force) in cases {
        let (mass, g) = (2.0, 9.81);
        let shaft = Fmu::new("shaft");
        let loads = [("F_x", force[0]), ("F_y", force[1]), ("F_z", force[2]), ("M", mass), ("g", g)];
        assert_eq!(shaft.set(parameters), OK, "{}", shaft.last_message());
        assert_eq!(shaft.set(&loads), OK, "{}", shaft.last_message());
        shaft.initialize();
        let q_sabb = get(&shaft, &["delta_x", "delta_y", "delta_z"]);

        let load = [force[0], force[1] + mass * g, force[2]];
        let element = Fmu::element("element");
        assert_eq!(element.set(parameters), OK, "{}", element.last_message());
        let statics = [("F_static_x", load[0]), ("F_static_y", load[1]), ("F_static_z", load[2])];
        assert_eq!(element.set(&statics), OK, "{}", element.last_message());
        element.initialize();
        let q = get(&element, &["delta_static_x", "delta_static_y", "delta_static_z"]);
        let scale = q_sabb.iter().map(|x| x.abs()).fold(0.0, f64::max);
        for k in 0..3 {
            assert!((q[k] - q_sabb[k]).abs() <= 1e-9 * scale, "{parameters:?}: {q:?} against sabb.fmu's {q_sabb:?}");
        }
        // At that displacement, at rest, the element's force is the load.
        set_inputs(&element, &[q[0], q[1], q[2], 0.0, 0.0, 0.0, 0.0]);
        let fb = get(&element, &FB);
        let norm = Vector3::from(load).norm();
        for k in 0..3 {
            assert!((fb[k] - load[k]).abs() <= 1e-9 * norm, "{parameters:?}: Fb {fb:?} against the load {load:?}");
        }
    }
}

#[test]
fn delta_static_is_solved_in_initialization_mode_and_follows_its_load() {
    let f = Fmu::element("element");
    assert_eq!(f.setup(), OK);
    assert_eq!(f.enter(), OK);
    // No load: the centre (no clearance, no waviness).
    assert_eq!(get(&f, &["delta_static_x", "delta_static_y", "delta_static_z"]), vec![0.0; 3]);
    assert_eq!(f.set(&[("F_static_y", 1000.0)]), OK);
    let light = get(&f, &["delta_static_y"])[0];
    assert_eq!(f.set(&[("F_static_y", 4000.0)]), OK);
    let heavy = get(&f, &["delta_static_y"])[0];
    // Hertz: q grows as load^(2/3) where every loaded ball stays loaded; more balls take it.
    assert!(light > 0.0 && heavy > light && heavy < light * 4f64.powf(2.0 / 3.0) * 1.01, "{light} {heavy}");
    assert_eq!(f.exit(), OK, "{}", f.last_message());
    assert_eq!(get(&f, &["delta_static_y"])[0], heavy);
    let (status, after_init) = f.get_state();
    assert_eq!(status, OK);
    // A calculated parameter is never set, and F_static is fixed after initialization;
    // each refusal is undone by restoring the FMU state.
    assert_eq!(f.set(&[("delta_static_y", 1e-6)]), ERROR);
    assert!(f.last_message().contains("delta_static_y is a calculated parameter"), "{}", f.last_message());
    assert_eq!(f.set_state(after_init), OK, "{}", f.last_message());
    assert_eq!(f.set(&[("F_static_y", 10.0)]), ERROR);
    assert!(f.last_message().contains("F_static_y is a fixed parameter"), "{}", f.last_message());
    assert_eq!(f.set_state(after_init), OK, "{}", f.last_message());
    assert_eq!(get(&f, &["delta_static_y"])[0], heavy);
    // Reset brings back the start value; an FMU state carries the load, also through bytes.
    let bytes = f.serialize(after_init);
    assert_eq!(f.reset(), OK);
    assert_eq!(f.setup(), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(get(&f, &["F_static_y", "delta_static_y"]), vec![0.0, 0.0]);
    let (status, restored) = f.deserialize(&bytes);
    assert_eq!(status, OK, "{}", f.last_message());
    assert_eq!(f.set_state(restored), OK, "{}", f.last_message());
    assert_eq!(get(&f, &["F_static_y", "delta_static_y"]), vec![4000.0, heavy]);
}

#[test]
fn a_static_load_out_of_range_is_refused_naming_it() {
    let f = Fmu::element("element");
    assert_eq!(f.set(&[("F_static_z", 2e6)]), ERROR);
    let m = f.last_message();
    assert!(m.contains("F_static_z = 2000000") && m.contains("[-1000000, 1000000] N"), "{m}");
    assert_eq!(f.set(&[("F_static_z", f64::NAN)]), ERROR);
}
