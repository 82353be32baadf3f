//! FMI 2.0 Model Exchange through the C ABI of the packaged FMUs, on both: every function
//! in every state of the model-exchange state machine (standard §3.2.3), the functions of
//! co-simulation refused on a model-exchange instance and the other way round, bad
//! arguments refused with the state unchanged, the derivatives against the co-simulation's
//! outputs, FMU states, and threads.

mod abi;

use std::ptr::{null, null_mut};

use abi::*;
use fmi_sys::fmi2::*;

const MODELS: [&Model; 2] = [&SABB, &ELEMENT];

/// The number of continuous states of each model.
fn nx(model: &Model) -> usize {
    if model.identifier == "sabb" {
        7
    } else {
        1
    }
}

fn instance(model: &'static Model, name: &str) -> Fmu {
    Fmu::of_type(api_for(model), model, name, fmi2Type_fmi2ModelExchange)
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Instantiated,
    InitializationMode,
    EventMode,
    ContinuousTimeMode,
    Terminated,
    Error,
}
use Phase::*;
const PHASES: [Phase; 6] = [Instantiated, InitializationMode, EventMode, ContinuousTimeMode, Terminated, Error];

/// Into continuous-time mode: initialized, one event iteration, then continuous time.
fn to_continuous_time(fmu: &Fmu) {
    fmu.initialize();
    let mut info: fmi2EventInfo = unsafe { std::mem::zeroed() };
    assert_eq!(unsafe { (fmu.api.fmi2NewDiscreteStates)(fmu.c, &mut info) }, OK);
    assert_eq!(info.newDiscreteStatesNeeded, 0);
    assert_eq!(unsafe { (fmu.api.fmi2EnterContinuousTimeMode)(fmu.c) }, OK);
}

/// A model-exchange instance driven into `phase` by legal calls (and, for Error, one illegal one).
fn in_phase(model: &'static Model, phase: Phase) -> Fmu {
    let fmu = instance(model, &format!("{phase:?}"));
    match phase {
        Instantiated => {}
        InitializationMode => {
            assert_eq!(fmu.setup(), OK);
            assert_eq!(fmu.enter(), OK);
        }
        EventMode => fmu.initialize(),
        ContinuousTimeMode => to_continuous_time(&fmu),
        Terminated => {
            fmu.initialize();
            assert_eq!(unsafe { (fmu.api.fmi2Terminate)(fmu.c) }, OK);
        }
        Error => {
            fmu.initialize();
            assert_eq!(fmu.enter(), ERROR);
        }
    }
    fmu.take_log();
    fmu
}

type Call = fn(&Fmu) -> fmi2Status;

/// (name, the call with valid arguments, the states where the standard allows it).
fn calls() -> Vec<(&'static str, Call, &'static [Phase])> {
    const ALL: &[Phase] = &PHASES;
    const GET: &[Phase] = &[InitializationMode, EventMode, ContinuousTimeMode, Terminated, Error];
    const SET: &[Phase] = &[Instantiated, InitializationMode, EventMode, ContinuousTimeMode];
    const INDICATORS: &[Phase] = GET;
    const DERIVATIVES: &[Phase] = &[EventMode, ContinuousTimeMode, Terminated, Error];
    const NOMINALS: &[Phase] = &[Instantiated, EventMode, ContinuousTimeMode, Terminated, Error];
    vec![
        ("fmi2SetDebugLogging", |f| unsafe { (f.api.fmi2SetDebugLogging)(f.c, 1, 0, null()) }, ALL),
        ("fmi2SetupExperiment", |f| f.setup(), &[Instantiated]),
        ("fmi2EnterInitializationMode", |f| f.enter(), &[Instantiated]),
        ("fmi2ExitInitializationMode", |f| f.exit(), &[InitializationMode]),
        ("fmi2Terminate", |f| unsafe { (f.api.fmi2Terminate)(f.c) }, &[EventMode, ContinuousTimeMode]),
        ("fmi2Reset", |f| f.reset(), ALL),
        ("fmi2GetReal", |f| f.get(&[f.model.variables[0].name]).0, GET),
        ("fmi2SetReal", |f| f.set(&[(f.model.variables[0].name, 1e-6)]), SET),
        (
            "fmi2SetInteger",
            |f| unsafe { (f.api.fmi2SetInteger)(f.c, null(), 0, null()) },
            &[Instantiated, InitializationMode, EventMode],
        ),
        (
            "fmi2GetFMUstate+Free",
            |f| {
                let (s, mut state) = f.get_state();
                if s != OK {
                    return s;
                }
                unsafe { (f.api.fmi2FreeFMUstate)(f.c, &mut state) }
            },
            ALL,
        ),
        (
            "fmi2GetDirectionalDerivative",
            |f| {
                let (unknown, known, mut out) = (f.model.vr("Ft_y"), f.model.vr("omega_s"), 0.0);
                unsafe { (f.api.fmi2GetDirectionalDerivative)(f.c, &unknown, 1, &known, 1, &1.0, &mut out) }
            },
            GET,
        ),
        ("fmi2EnterEventMode", |f| unsafe { (f.api.fmi2EnterEventMode)(f.c) }, &[EventMode, ContinuousTimeMode]),
        (
            "fmi2NewDiscreteStates",
            |f| {
                let mut info: fmi2EventInfo = unsafe { std::mem::zeroed() };
                unsafe { (f.api.fmi2NewDiscreteStates)(f.c, &mut info) }
            },
            &[EventMode],
        ),
        ("fmi2EnterContinuousTimeMode", |f| unsafe { (f.api.fmi2EnterContinuousTimeMode)(f.c) }, &[EventMode]),
        (
            "fmi2CompletedIntegratorStep",
            |f| {
                let (mut enter, mut terminate) = (1, 1);
                let s = unsafe { (f.api.fmi2CompletedIntegratorStep)(f.c, 1, &mut enter, &mut terminate) };
                assert!(s != OK || (enter, terminate) == (0, 0));
                s
            },
            &[ContinuousTimeMode],
        ),
        ("fmi2SetTime", |f| unsafe { (f.api.fmi2SetTime)(f.c, 0.0) }, &[EventMode, ContinuousTimeMode]),
        (
            "fmi2SetContinuousStates",
            |f| {
                let mut x = [0.0; 7];
                x[nx(f.model) - 1] = 0.5;
                unsafe { (f.api.fmi2SetContinuousStates)(f.c, x.as_ptr(), nx(f.model)) }
            },
            &[ContinuousTimeMode],
        ),
        (
            "fmi2GetContinuousStates",
            |f| unsafe { (f.api.fmi2GetContinuousStates)(f.c, [0.0; 7].as_mut_ptr(), nx(f.model)) },
            INDICATORS,
        ),
        (
            "fmi2GetDerivatives",
            |f| unsafe { (f.api.fmi2GetDerivatives)(f.c, [0.0; 7].as_mut_ptr(), nx(f.model)) },
            DERIVATIVES,
        ),
        (
            "fmi2GetEventIndicators",
            |f| unsafe { (f.api.fmi2GetEventIndicators)(f.c, [0.0; 4].as_mut_ptr(), 4) },
            INDICATORS,
        ),
        (
            "fmi2GetNominalsOfContinuousStates",
            |f| unsafe { (f.api.fmi2GetNominalsOfContinuousStates)(f.c, [0.0; 7].as_mut_ptr(), nx(f.model)) },
            NOMINALS,
        ),
    ]
}

#[test]
fn every_function_in_every_state_follows_the_model_exchange_state_machine() {
    let mut tried = 0;
    for model in MODELS {
        for phase in PHASES {
            for (name, call, allowed) in calls() {
                let fmu = in_phase(model, phase);
                let status = call(&fmu);
                tried += 1;
                if allowed.contains(&phase) {
                    assert_eq!(status, OK, "{}: {name} in {phase:?}: {:?}", model.identifier, fmu.take_log());
                } else {
                    assert_eq!(status, ERROR, "{}: {name} must be refused in {phase:?}", model.identifier);
                    let message = fmu.last_message();
                    assert!(message.contains("not allowed"), "{name} in {phase:?}: message {message:?}");
                }
            }
        }
    }
    println!("model-exchange state machine: {tried} calls tried");
}

#[test]
fn each_interface_refuses_the_functions_of_the_other_naming_it() {
    for model in MODELS {
        // Co-simulation functions on a model-exchange instance, in a state where the
        // co-simulation table would allow them.
        let me = instance(model, "me");
        me.initialize();
        let derivative = unsafe { (me.api.fmi2SetRealInputDerivatives)(me.c, &model.vr("omega_s"), 1, &1, &1.0) };
        assert_eq!(derivative, ERROR);
        assert!(me.last_message().contains("is a function of co-simulation"), "{}", me.last_message());
        let me = instance(model, "me");
        to_continuous_time(&me);
        assert_eq!(me.step(0.0, 1e-3), ERROR);
        assert!(me.last_message().contains("instantiated for model exchange"), "{}", me.last_message());
        // Model-exchange functions on a co-simulation instance.
        let cs = Fmu::of(api_for(model), model, "cs");
        let nominals = unsafe { (cs.api.fmi2GetNominalsOfContinuousStates)(cs.c, [0.0; 7].as_mut_ptr(), nx(model)) };
        assert_eq!(nominals, ERROR);
        assert!(cs.last_message().contains("is a function of model exchange"), "{}", cs.last_message());
        let cs = Fmu::of(api_for(model), model, "cs");
        cs.initialize();
        let states = unsafe { (cs.api.fmi2GetContinuousStates)(cs.c, [0.0; 7].as_mut_ptr(), nx(model)) };
        assert_eq!(states, ERROR);
    }
}

fn states(fmu: &Fmu) -> Vec<f64> {
    let mut x = vec![0.0; nx(fmu.model)];
    assert_eq!(unsafe { (fmu.api.fmi2GetContinuousStates)(fmu.c, x.as_mut_ptr(), x.len()) }, OK);
    x
}

fn derivatives(fmu: &Fmu) -> Vec<f64> {
    let mut dx = vec![0.0; nx(fmu.model)];
    assert_eq!(unsafe { (fmu.api.fmi2GetDerivatives)(fmu.c, dx.as_mut_ptr(), dx.len()) }, OK);
    dx
}

#[test]
fn bad_lengths_non_finite_states_and_null_pointers_are_refused_and_change_nothing() {
    for model in MODELS {
        let fmu = instance(model, "bad");
        to_continuous_time(&fmu);
        let (x, dx) = (states(&fmu), derivatives(&fmu));
        let n = nx(model);
        let mut buffer = [0.0; 8];
        assert_eq!(unsafe { (fmu.api.fmi2GetDerivatives)(fmu.c, buffer.as_mut_ptr(), n + 1) }, ERROR);
        assert!(fmu.last_message().contains(&format!("nx = {} is not allowed: this FMU has {n}", n + 1)));
        // Refused calls put the instance into the error state; a reset and the same
        // start give the same states and derivatives again.
        let fmu = instance(model, "bad");
        to_continuous_time(&fmu);
        assert_eq!(unsafe { (fmu.api.fmi2GetEventIndicators)(fmu.c, buffer.as_mut_ptr(), 3) }, ERROR);
        assert!(fmu.last_message().contains("ni = 3 is not allowed: this FMU has 4"), "{}", fmu.last_message());
        for bad in [f64::NAN, f64::INFINITY] {
            let fmu = instance(model, "bad");
            to_continuous_time(&fmu);
            let mut y = x.clone();
            y[n - 1] = bad;
            assert_eq!(unsafe { (fmu.api.fmi2SetContinuousStates)(fmu.c, y.as_ptr(), n) }, ERROR);
            let message = fmu.last_message();
            assert!(message.contains(&format!("x[{}] (theta_s) = {bad} is not allowed", n - 1)), "{message}");
            assert_eq!(unsafe { (fmu.api.fmi2GetDerivatives)(fmu.c, buffer.as_mut_ptr(), n) }, OK);
            assert_eq!(&buffer[..n], &dx[..], "the refused states changed the derivatives");
            assert_eq!(fmu.reset(), OK);
            to_continuous_time(&fmu);
            assert_eq!((states(&fmu), derivatives(&fmu)), (x.clone(), dx.clone()));
        }
        let fmu = instance(model, "null");
        to_continuous_time(&fmu);
        assert_eq!(unsafe { (fmu.api.fmi2SetContinuousStates)(fmu.c, null(), n) }, ERROR);
        assert_eq!(unsafe { (fmu.api.fmi2GetDerivatives)(fmu.c, null_mut(), n) }, ERROR);
        assert_eq!(unsafe { (fmu.api.fmi2NewDiscreteStates)(fmu.c, null_mut()) }, ERROR);
        assert!(fmu.last_message().contains("eventInfo is NULL"));
        let mut flag = 0;
        assert_eq!(unsafe { (fmu.api.fmi2CompletedIntegratorStep)(fmu.c, 1, null_mut(), &mut flag) }, ERROR);
        let fmu = instance(model, "time");
        to_continuous_time(&fmu);
        assert_eq!(unsafe { (fmu.api.fmi2SetTime)(fmu.c, f64::NAN) }, ERROR);
        assert!(fmu.last_message().contains("time = NaN is not allowed"), "{}", fmu.last_message());
    }
}

#[test]
fn the_derivatives_are_the_velocity_and_acceleration_outputs_of_the_same_state() {
    let fmu = instance(&SABB, "derivatives");
    assert_eq!(fmu.set(&[("F_y", 2000.0), ("F_z", 40.0), ("e", 0.02)]), OK);
    to_continuous_time(&fmu);
    assert_eq!(fmu.set(&[("omega_s", 50.0)]), OK);
    let mut x = states(&fmu);
    // A state off the equilibrium, moving.
    x[1] += 2e-7;
    x[3] = 1e-3;
    x[6] = 0.3;
    assert_eq!(unsafe { (fmu.api.fmi2SetTime)(fmu.c, 0.01) }, OK);
    assert_eq!(unsafe { (fmu.api.fmi2SetContinuousStates)(fmu.c, x.as_ptr(), 7) }, OK);
    let dx = derivatives(&fmu);
    let (_, out) = fmu.get(&["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z", "theta_s"]);
    assert_eq!(out, x, "the outputs are the states set");
    let (_, rates) = fmu.get(&["v_x", "v_y", "v_z", "a_x", "a_y", "a_z", "der(theta_s)"]);
    assert_eq!(dx, rates, "the derivatives are the outputs that declare them");
    assert_eq!(dx[6], 50.0);
    // The element: θ_s' = ω_s, and its forces follow the state θ_s that the host sets.
    let element = instance(&ELEMENT, "derivatives");
    assert_eq!(element.set(&[("P_orw", 1e-6)]), OK);
    to_continuous_time(&element);
    assert_eq!(element.set(&[("delta_y", 1.5e-5), ("omega_s", 40.0)]), OK);
    let before = element.get(&["Ft_y"]).1[0];
    assert_eq!(unsafe { (element.api.fmi2SetContinuousStates)(element.c, [0.7].as_ptr(), 1) }, OK);
    assert_eq!(derivatives(&element), vec![40.0]);
    assert_eq!(element.get(&["theta_s"]).1, vec![0.7]);
    assert_ne!(element.get(&["Ft_y"]).1[0], before, "the forces depend on the state θ_s");
}

#[test]
fn fmu_states_in_model_exchange_round_trip_through_bytes() {
    for model in MODELS {
        let fmu = instance(model, "state");
        to_continuous_time(&fmu);
        let mut x = states(&fmu);
        x[nx(model) - 1] = 1.25;
        assert_eq!(unsafe { (fmu.api.fmi2SetTime)(fmu.c, 0.02) }, OK);
        assert_eq!(unsafe { (fmu.api.fmi2SetContinuousStates)(fmu.c, x.as_ptr(), x.len()) }, OK);
        let (dx, z) = (derivatives(&fmu), indicators(&fmu));
        let (s, state) = fmu.get_state();
        assert_eq!(s, OK);
        let bytes = fmu.serialize(state);
        // Move on, then come back through the serialized copy in another instance.
        let mut y = x.clone();
        y[nx(model) - 1] = 2.5;
        assert_eq!(unsafe { (fmu.api.fmi2SetContinuousStates)(fmu.c, y.as_ptr(), y.len()) }, OK);
        assert_ne!(states(&fmu), x);
        assert_eq!(fmu.set_state(state), OK);
        assert_eq!((states(&fmu), derivatives(&fmu), indicators(&fmu)), (x.clone(), dx.clone(), z.clone()));
        let other = instance(model, "other");
        let (s, copy) = other.deserialize(&bytes);
        assert_eq!(s, OK, "{}", other.last_message());
        assert_eq!(other.set_state(copy), OK, "{}", other.last_message());
        assert_eq!((states(&other), derivatives(&other), indicators(&other)), (x, dx, z));
        // In continuous-time mode, where it was captured.
        assert_eq!(unsafe { (other.api.fmi2SetTime)(other.c, 0.03) }, OK);
    }
}

fn indicators(fmu: &Fmu) -> Vec<f64> {
    let mut z = vec![0.0; 4];
    assert_eq!(unsafe { (fmu.api.fmi2GetEventIndicators)(fmu.c, z.as_mut_ptr(), 4) }, OK);
    z
}

#[test]
fn the_event_indicators_change_sign_exactly_where_a_ball_crosses_a_rectangular_spall_edge() {
    // No spall, or a half-sine one: nothing jumps, the indicators stay 1.
    let plain = instance(&SABB, "plain");
    assert_eq!(plain.set(&[("spall_or_depth", 2e-5)]), OK);
    to_continuous_time(&plain);
    assert_eq!(indicators(&plain), vec![1.0; 4]);
    // A rectangular spall on each race: the derivatives jump exactly between two angles
    // where an indicator changes sign, and nowhere else.
    let fmu = instance(&SABB, "edges");
    assert_eq!(fmu.set(&[("F_y", 2000.0), ("spall_or_depth", 2e-5), ("spall_ir_depth", 2e-5)]), OK);
    assert_eq!(unsafe { (fmu.api.fmi2SetInteger)(fmu.c, &SABB.vr("spall_profile"), 1, &1) }, OK);
    to_continuous_time(&fmu);
    assert_eq!(fmu.set(&[("omega_s", 50.0)]), OK);
    let x0 = states(&fmu);
    let at = |theta: f64| {
        let mut x = x0.clone();
        x[6] = theta;
        assert_eq!(unsafe { (fmu.api.fmi2SetContinuousStates)(fmu.c, x.as_ptr(), 7) }, OK);
        // A new event at each angle: the balls over the spall are those of this angle on.
        assert_eq!(unsafe { (fmu.api.fmi2EnterEventMode)(fmu.c) }, OK);
        let mut info: fmi2EventInfo = unsafe { std::mem::zeroed() };
        assert_eq!(unsafe { (fmu.api.fmi2NewDiscreteStates)(fmu.c, &mut info) }, OK);
        assert_eq!(unsafe { (fmu.api.fmi2EnterContinuousTimeMode)(fmu.c) }, OK);
        (indicators(&fmu), derivatives(&fmu)[3..6].to_vec())
    };
    // Over one shaft turn in steps of 3e-4 rad: the acceleration changes smoothly by at most
    // 0.04 m/s² per step (the balls' varying compliance; measured) and by 6 m/s² or more
    // where a loaded ball reaches the edge of a spall 20 µm deep (measured); 1 m/s² tells
    // the two apart, and both margins are checked to stay at 4 or more.
    let (mut crossings, mut jumps, mut smooth, mut smallest_jump) = (0, 0, 0.0_f64, f64::INFINITY);
    let n = 20_000;
    let (mut z, mut a) = at(0.0);
    for k in 1..=n {
        let (z1, a1) = at(std::f64::consts::TAU * k as f64 / n as f64);
        let crossed = z.iter().zip(&z1).filter(|(p, q)| p.signum() != q.signum()).count();
        let change = a.iter().zip(&a1).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
        let jumped = change > 1.0;
        assert!(
            !jumped || crossed > 0,
            "the acceleration jumped by {change} between steps {} and {k} with no indicator crossing",
            k - 1
        );
        if crossed == 0 {
            smooth = smooth.max(change);
        } else if jumped {
            smallest_jump = smallest_jump.min(change);
        }
        crossings += crossed;
        jumps += jumped as usize;
        (z, a) = (z1, a1);
    }
    println!(
        "one shaft turn: {crossings} indicator crossings, {jumps} jumps of the acceleration (smallest {smallest_jump:.3} \
         m/s²); largest change between two angles with no crossing {smooth:.2e} m/s²"
    );
    assert!(jumps > 0 && crossings >= jumps);
    assert!(smooth < 0.25 && smallest_jump > 4.0, "the threshold of 1 m/s² has too little margin");
}

#[test]
fn instances_in_threads_give_the_serial_derivatives_bit_for_bit() {
    let run = |seed: u64| {
        let fmu = instance(&SABB, &format!("thread {seed}"));
        assert_eq!(fmu.set(&[("F_y", 1000.0 + seed as f64), ("spall_or_depth", 1e-5)]), OK);
        to_continuous_time(&fmu);
        let mut x = states(&fmu);
        let mut out = Vec::new();
        for k in 0..200 {
            x[6] = 0.01 * k as f64;
            x[1] += 1e-9;
            assert_eq!(unsafe { (fmu.api.fmi2SetContinuousStates)(fmu.c, x.as_ptr(), 7) }, OK);
            out.extend(derivatives(&fmu));
        }
        out
    };
    let serial: Vec<Vec<f64>> = (0..8).map(run).collect();
    let threads: Vec<_> = (0..8).map(|seed| std::thread::spawn(move || run(seed))).collect();
    for (seed, thread) in threads.into_iter().enumerate() {
        assert_eq!(thread.join().unwrap(), serial[seed], "thread {seed}");
    }
}

/// fmi2GetDirectionalDerivative of sabb.fmu's unknowns `unknown` along the known `known`.
fn directional(fmu: &Fmu, unknown: &[u32], known: u32) -> Vec<f64> {
    let mut out = vec![0.0; unknown.len()];
    let status = unsafe {
        (fmu.api.fmi2GetDirectionalDerivative)(
            fmu.c,
            unknown.as_ptr(),
            unknown.len(),
            &known,
            1,
            &1.0,
            out.as_mut_ptr(),
        )
    };
    assert_eq!(status, OK, "{}", fmu.last_message());
    out
}

#[test]
fn sabbs_state_jacobian_is_the_derivatives_difference_quotient() {
    let derivatives_vrs: Vec<u32> =
        ["v_x", "v_y", "v_z", "a_x", "a_y", "a_z", "der(theta_s)"].iter().map(|n| SABB.vr(n)).collect();
    let states_vrs: Vec<u32> =
        ["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z", "theta_s"].iter().map(|n| SABB.vr(n)).collect();
    for sigma in [0.0025, 2.5e-5] {
        let fmu = instance(&SABB, "jacobian");
        assert_eq!(fmu.set(&[("F_y", 2000.0), ("F_z", 40.0), ("e", 0.02), ("sigma", sigma), ("P_orw", 1e-6)]), OK);
        to_continuous_time(&fmu);
        assert_eq!(fmu.set(&[("omega_s", 50.0)]), OK);
        let mut x = states(&fmu);
        x[3] = 2e-3;
        x[4] = -1e-3;
        x[6] = 0.4;
        let set = |y: &[f64]| assert_eq!(unsafe { (fmu.api.fmi2SetContinuousStates)(fmu.c, y.as_ptr(), 7) }, OK);
        set(&x);
        let scales = [1e-9, 1e-9, 1e-9, 1e-6, 1e-6, 1e-6, 1e-6];
        let mut worst = 0.0_f64;
        for (k, &known) in states_vrs.iter().enumerate() {
            set(&x);
            let exact = directional(&fmu, &derivatives_vrs, known);
            let (mut plus, mut minus) = (x.clone(), x.clone());
            plus[k] += scales[k];
            minus[k] -= scales[k];
            set(&plus);
            let f_plus = derivatives(&fmu);
            set(&minus);
            let f_minus = derivatives(&fmu);
            for i in 0..7 {
                let quotient = (f_plus[i] - f_minus[i]) / (2.0 * scales[k]);
                let error = (exact[i] - quotient).abs() / exact[i].abs().max(quotient.abs()).max(1e-3);
                assert!(error < 1e-4, "sigma = {sigma}: d f_{i} / d x_{k}: exact {} against {quotient}", exact[i]);
                worst = worst.max(error);
            }
        }
        // Along the inputs: a = (F + ...)/M, so da/dF = 1/M; d der(theta_s)/d omega_s = 1.
        set(&x);
        let by_load = directional(&fmu, &derivatives_vrs, SABB.vr("F_y"));
        assert_eq!(by_load, vec![0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0]);
        assert_eq!(directional(&fmu, &derivatives_vrs, SABB.vr("omega_s"))[6], 1.0);
        println!("sigma = {sigma}: worst relative difference of the state Jacobian {worst:.1e}");
    }
    // In co-simulation the knowns are the inputs alone: a state is refused, naming them.
    let cs = Fmu::of(api_for(&SABB), &SABB, "cs");
    cs.initialize();
    assert_eq!(directional(&cs, &[SABB.vr("a_y"), SABB.vr("delta_y")], SABB.vr("F_y")), vec![0.5, 0.0]);
    let mut out = [0.0];
    let known = SABB.vr("delta_y");
    let status =
        unsafe { (cs.api.fmi2GetDirectionalDerivative)(cs.c, &SABB.vr("a_y"), 1, &known, 1, &1.0, out.as_mut_ptr()) };
    assert_eq!(status, ERROR);
    assert!(cs.last_message().contains("the knowns are the inputs"), "{}", cs.last_message());
}
