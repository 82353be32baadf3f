//! Robustness and conformance through the C ABI of the packaged FMUs: every
//! function in every state, null pointers, bad value references, absurd values,
//! hostile but finite operation, FMU states, threads. The checks of the C ABI run on
//! both FMUs, sabb.fmu and sabb_element.fmu (`MODELS`).

mod abi;

use std::ffi::CString;
use std::ptr::{null, null_mut};

use abi::*;
use fmi_sys::fmi2::*;
use sabb::fmi::variables::{Causality, Kind};

const MODELS: [&Model; 2] = [&SABB, &ELEMENT];

/// Variables the checks use, by model: an input with a value inside its range, and an output.
struct Names {
    input: (&'static str, f64),
    output: &'static str,
}

fn names(model: &Model) -> Names {
    if model.identifier == "sabb" {
        Names { input: ("F_y", 100.0), output: "delta_y" }
    } else {
        Names { input: ("delta_y", 1e-6), output: "Ft_y" }
    }
}

/// The states each model can be driven into: the force element has no integrator, so no
/// step of it fails.
fn phases(model: &Model) -> Vec<Phase> {
    PHASES.iter().copied().filter(|p| model.identifier == "sabb" || *p != StepFailed).collect()
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
}
use Phase::*;
const PHASES: [Phase; 6] = [Instantiated, InitializationMode, StepComplete, StepFailed, Terminated, Error];

/// An instance driven into `phase` by legal calls (and, for Error, one illegal one).
fn in_phase(model: &'static Model, phase: Phase) -> Fmu {
    let fmu = Fmu::of(api_for(model), model, &format!("{phase:?}"));
    match phase {
        Instantiated => {}
        InitializationMode => {
            assert_eq!(fmu.setup(), OK);
            assert_eq!(fmu.enter(), OK);
        }
        StepComplete | Terminated | Error => {
            fmu.initialize();
            assert_eq!(fmu.step(0.0, 1e-3), OK);
            if phase == Terminated {
                assert_eq!(unsafe { (fmu.api.fmi2Terminate)(fmu.c) }, OK);
            }
            if phase == Error {
                assert_eq!(fmu.enter(), ERROR);
            }
        }
        StepFailed => {
            // Explicit RK4 far above its stability limit: the step diverges.
            assert_eq!(fmu.set(&[("solver", 1.0), ("rk4_step", 1e-3), ("F_y", 2000.0)]), OK);
            fmu.initialize();
            assert_eq!(fmu.step(0.0, 1.0), DISCARD, "{}", fmu.last_message());
        }
    }
    fmu.take_log();
    fmu
}

type Call = fn(&Fmu) -> fmi2Status;

/// (name, the call with valid arguments, the states where the standard allows it, status when allowed).
fn calls() -> Vec<(&'static str, Call, &'static [Phase], fmi2Status)> {
    const ALL: &[Phase] = &PHASES;
    const GET: &[Phase] = &[InitializationMode, StepComplete, StepFailed, Terminated, Error];
    const SET: &[Phase] = &[Instantiated, InitializationMode, StepComplete];
    const STATUS: &[Phase] = &[StepComplete, StepFailed, Terminated];
    const OUT_DER: &[Phase] = &[StepComplete, StepFailed, Terminated, Error];
    vec![
        ("fmi2SetDebugLogging", |f| unsafe { (f.api.fmi2SetDebugLogging)(f.c, 1, 0, null()) }, ALL, OK),
        ("fmi2SetupExperiment", |f| f.setup(), &[Instantiated], OK),
        ("fmi2EnterInitializationMode", |f| f.enter(), &[Instantiated], OK),
        ("fmi2ExitInitializationMode", |f| f.exit(), &[InitializationMode], OK),
        ("fmi2Terminate", |f| unsafe { (f.api.fmi2Terminate)(f.c) }, &[StepComplete, StepFailed], OK),
        ("fmi2Reset", |f| f.reset(), ALL, OK),
        ("fmi2GetReal", |f| f.get(&[names(f.model).input.0]).0, GET, OK),
        (
            "fmi2GetInteger",
            |f| {
                let mut n = 0;
                unsafe { (f.api.fmi2GetInteger)(f.c, &f.model.vr("N_b"), 1, &mut n) }
            },
            GET,
            OK,
        ),
        ("fmi2GetBoolean", |f| unsafe { (f.api.fmi2GetBoolean)(f.c, null(), 0, null_mut()) }, GET, OK),
        ("fmi2GetString", |f| unsafe { (f.api.fmi2GetString)(f.c, null(), 0, null_mut()) }, GET, OK),
        ("fmi2SetReal", |f| f.set(&[names(f.model).input]), SET, OK),
        ("fmi2SetInteger", |f| unsafe { (f.api.fmi2SetInteger)(f.c, null(), 0, null()) }, SET, OK),
        ("fmi2SetBoolean", |f| unsafe { (f.api.fmi2SetBoolean)(f.c, null(), 0, null()) }, SET, OK),
        ("fmi2SetString", |f| unsafe { (f.api.fmi2SetString)(f.c, null(), 0, null()) }, SET, OK),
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
            OK,
        ),
        (
            "fmi2SetRealInputDerivatives",
            |f| unsafe { (f.api.fmi2SetRealInputDerivatives)(f.c, &f.model.vr("omega_s"), 1, &1, &10.0) },
            SET,
            OK,
        ),
        (
            "fmi2GetRealOutputDerivatives",
            |f| {
                let mut d = 0.0;
                let output = f.model.vr(names(f.model).output);
                unsafe { (f.api.fmi2GetRealOutputDerivatives)(f.c, &output, 1, &1, &mut d) }
            },
            OUT_DER,
            OK,
        ),
        (
            "fmi2DoStep",
            |f| {
                let (_, t) = {
                    let mut t = 0.0;
                    let s = unsafe { (f.api.fmi2GetRealStatus)(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) };
                    (s, t)
                };
                f.step(t, 1e-3)
            },
            &[StepComplete],
            OK,
        ),
        ("fmi2CancelStep", |f| unsafe { (f.api.fmi2CancelStep)(f.c) }, &[], OK),
        (
            "fmi2GetStatus",
            |f| {
                let mut s = 0;
                unsafe { (f.api.fmi2GetStatus)(f.c, fmi2StatusKind_fmi2DoStepStatus, &mut s) }
            },
            STATUS,
            OK,
        ),
        (
            "fmi2GetRealStatus",
            |f| {
                let mut t = 0.0;
                unsafe { (f.api.fmi2GetRealStatus)(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) }
            },
            STATUS,
            OK,
        ),
        (
            "fmi2GetBooleanStatus",
            |f| {
                let mut b = 0;
                unsafe { (f.api.fmi2GetBooleanStatus)(f.c, fmi2StatusKind_fmi2Terminated, &mut b) }
            },
            STATUS,
            OK,
        ),
        (
            "fmi2GetIntegerStatus",
            |f| {
                let mut n = 0;
                unsafe { (f.api.fmi2GetIntegerStatus)(f.c, fmi2StatusKind_fmi2DoStepStatus, &mut n) }
            },
            STATUS,
            DISCARD,
        ),
        (
            "fmi2GetStringStatus",
            |f| {
                let mut s: fmi2String = null();
                unsafe { (f.api.fmi2GetStringStatus)(f.c, fmi2StatusKind_fmi2PendingStatus, &mut s) }
            },
            STATUS,
            DISCARD,
        ),
    ]
}

#[test]
fn every_function_in_every_state_follows_the_standards_state_machine() {
    let mut tried = 0;
    for model in MODELS {
        for phase in phases(model) {
            for (name, call, allowed, when_allowed) in calls() {
                let fmu = in_phase(model, phase);
                let status = call(&fmu);
                tried += 1;
                if allowed.contains(&phase) {
                    assert_eq!(status, when_allowed, "{}: {name} in {phase:?}: {:?}", model.identifier, fmu.take_log());
                } else {
                    assert_eq!(status, ERROR, "{}: {name} must be refused in {phase:?}", model.identifier);
                    let message = fmu.last_message();
                    assert!(message.contains("not allowed"), "{name} in {phase:?}: message {message:?}");
                }
            }
        }
    }
    // Directional derivatives: both FMUs provide them wherever the getters are allowed.
    const GET: &[Phase] = &[InitializationMode, StepComplete, StepFailed, Terminated, Error];
    for model in MODELS {
        for phase in phases(model) {
            let fmu = in_phase(model, phase);
            let status =
                unsafe { (fmu.api.fmi2GetDirectionalDerivative)(fmu.c, null(), 0, null(), 0, null(), null_mut()) };
            if GET.contains(&phase) {
                assert_eq!(status, OK, "{phase:?}: {}", fmu.last_message());
            } else {
                assert_eq!(status, ERROR, "{}: {phase:?}", model.identifier);
                assert!(!fmu.last_message().is_empty());
            }
            tried += 1;
        }
    }
    println!("state machine: {tried} calls tried");
}

#[test]
fn after_an_error_reset_brings_the_instance_back() {
    for model in MODELS {
        for phase in phases(model) {
            let fmu = in_phase(model, phase);
            assert_eq!(fmu.step(123.0, 1e-3), ERROR);
            assert_eq!(fmu.step(0.0, 1e-3), ERROR, "the error state refuses stepping");
            assert_eq!(fmu.reset(), OK);
            fmu.initialize();
            assert_eq!(fmu.step(0.0, 1e-3), OK);
        }
    }
}

#[test]
fn null_pointers_are_refused_with_a_message() {
    for model in MODELS {
        null_pointers_are_refused(model);
    }
}

fn null_pointers_are_refused(model: &'static Model) {
    let fmu = in_phase(model, StepComplete);
    let api = fmu.api;
    let c = fmu.c;
    let n = 0;
    let vr0 = model.vr(names(model).output);
    let checks: Vec<(&str, Box<dyn Fn() -> fmi2Status>)> = vec![
        ("GetReal vr", Box::new(move || unsafe { (api.fmi2GetReal)(c, null(), 1, &mut 0.0) })),
        ("GetReal value", Box::new(move || unsafe { (api.fmi2GetReal)(c, &vr0, 1, null_mut()) })),
        ("SetReal value", Box::new(move || unsafe { (api.fmi2SetReal)(c, &vr0, 1, null()) })),
        ("GetInteger value", Box::new(move || unsafe { (api.fmi2GetInteger)(c, &vr0, 1, null_mut()) })),
        ("SetInteger vr", Box::new(move || unsafe { (api.fmi2SetInteger)(c, null(), 1, &n as *const i32) })),
        ("GetBoolean value", Box::new(move || unsafe { (api.fmi2GetBoolean)(c, &vr0, 1, null_mut()) })),
        ("SetString value", Box::new(move || unsafe { (api.fmi2SetString)(c, &vr0, 1, null()) })),
        ("SetDebugLogging categories", Box::new(move || unsafe { (api.fmi2SetDebugLogging)(c, 1, 2, null()) })),
        (
            "SetRealInputDerivatives order",
            Box::new(move || unsafe { (api.fmi2SetRealInputDerivatives)(c, &vr0, 1, null(), &1.0) }),
        ),
        (
            "GetRealOutputDerivatives value",
            Box::new(move || unsafe { (api.fmi2GetRealOutputDerivatives)(c, &vr0, 1, &1, null_mut()) }),
        ),
        ("GetFMUstate", Box::new(move || unsafe { (api.fmi2GetFMUstate)(c, null_mut()) })),
        ("SetFMUstate", Box::new(move || unsafe { (api.fmi2SetFMUstate)(c, null_mut()) })),
        ("FreeFMUstate", Box::new(move || unsafe { (api.fmi2FreeFMUstate)(c, null_mut()) })),
        (
            "SerializedFMUstateSize",
            Box::new(move || unsafe { (api.fmi2SerializedFMUstateSize)(c, null_mut(), &mut 0usize) }),
        ),
        (
            "DeSerializeFMUstate bytes",
            Box::new(move || unsafe { (api.fmi2DeSerializeFMUstate)(c, null(), 10, &mut null_mut()) }),
        ),
        (
            "GetStatus value",
            Box::new(move || unsafe { (api.fmi2GetStatus)(c, fmi2StatusKind_fmi2DoStepStatus, null_mut()) }),
        ),
        (
            "GetRealStatus value",
            Box::new(move || unsafe { (api.fmi2GetRealStatus)(c, fmi2StatusKind_fmi2LastSuccessfulTime, null_mut()) }),
        ),
        ("GetStatus kind 99", Box::new(move || unsafe { (api.fmi2GetStatus)(c, 99, &mut 0) })),
        (
            "GetDirectionalDerivative dvUnknown",
            Box::new(move || unsafe { (api.fmi2GetDirectionalDerivative)(c, &vr0, 1, &vr0, 1, &1.0, null_mut()) }),
        ),
    ];
    for (what, call) in checks {
        assert_eq!(call(), ERROR, "{what}");
        assert!(!fmu.last_message().is_empty(), "{what}: no message");
        assert_eq!(fmu.reset(), OK);
        fmu.initialize();
    }
    // A null or foreign component is refused without touching it.
    let garbage = [0u64; 8];
    for c in [null_mut(), garbage.as_ptr() as fmi2Component] {
        assert_eq!(unsafe { (api.fmi2DoStep)(c, 0.0, 1e-3, 1) }, ERROR);
        assert_eq!(unsafe { (api.fmi2GetReal)(c, &vr0, 1, &mut 0.0) }, ERROR);
        unsafe { (api.fmi2FreeInstance)(c) };
    }
}

#[test]
fn instantiate_refuses_what_it_cannot_run() {
    let api = api();
    let log = Log::default();
    let functions = callbacks(&log);
    let name = CString::new("x").unwrap();
    let wrong = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    let guid = guid();
    unsafe {
        assert!((api.fmi2Instantiate)(
            name.as_ptr(),
            fmi2Type_fmi2CoSimulation,
            wrong.as_ptr(),
            null(),
            &functions,
            0,
            0
        )
        .is_null());
        assert!(
            (api.fmi2Instantiate)(name.as_ptr(), fmi2Type_fmi2CoSimulation, null(), null(), &functions, 0, 0).is_null()
        );
        assert!(
            (api.fmi2Instantiate)(null(), fmi2Type_fmi2CoSimulation, guid.as_ptr(), null(), &functions, 0, 0).is_null()
        );
        assert!((api.fmi2Instantiate)(name.as_ptr(), 7, guid.as_ptr(), null(), &functions, 0, 0).is_null());
        assert!((api.fmi2Instantiate)(name.as_ptr(), fmi2Type_fmi2CoSimulation, guid.as_ptr(), null(), null(), 0, 0)
            .is_null());
        let no_logger = fmi2CallbackFunctions { logger: None, ..functions };
        assert!((api.fmi2Instantiate)(
            name.as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            null(),
            &no_logger,
            0,
            0
        )
        .is_null());
    }
    let messages = log.messages.lock().unwrap();
    assert_eq!(messages.len(), 4, "each refusal with a logger is explained: {messages:?}");
    assert!(messages.iter().any(|m| m.2.contains("GUID")));
    assert!(messages.iter().any(|m| m.2.contains("fmuType = 7 is not allowed")));
}

#[test]
fn bad_value_references_and_causalities_are_refused() {
    for model in MODELS {
        bad_value_references_are_refused(model);
    }
}

fn bad_value_references_are_refused(model: &'static Model) {
    let fmu = in_phase(model, StepComplete);
    let (input, output) = (names(model).input.0, names(model).output);
    let vr = |name: &str| model.vr(name);
    let cases: Vec<(&str, Box<dyn Fn(&Fmu) -> fmi2Status>)> = vec![
        ("unknown vr", Box::new(|f| unsafe { (f.api.fmi2GetReal)(f.c, &9999, 1, &mut 0.0) })),
        ("Integer vr with GetReal", Box::new(|f| unsafe { (f.api.fmi2GetReal)(f.c, &vr("N_b"), 1, &mut 0.0) })),
        ("Real vr with GetInteger", Box::new(|f| unsafe { (f.api.fmi2GetInteger)(f.c, &vr(input), 1, &mut 0) })),
        ("Real vr with GetBoolean", Box::new(|f| unsafe { (f.api.fmi2GetBoolean)(f.c, &vr(input), 1, &mut 0) })),
        ("set an output", Box::new(|f| f.set(&[(output, 0.0)]))),
        ("set a fixed parameter after initialization", Box::new(|f| f.set(&[("sigma", 0.001)]))),
        ("set an Integer parameter after initialization", Box::new(|f| f.set(&[("N_b", 12.0)]))),
        (
            "input derivative of a parameter",
            Box::new(|f| unsafe { (f.api.fmi2SetRealInputDerivatives)(f.c, &vr("sigma"), 1, &1, &1.0) }),
        ),
        (
            "input derivative of order 2",
            Box::new(|f| unsafe { (f.api.fmi2SetRealInputDerivatives)(f.c, &vr("omega_s"), 1, &2, &1.0) }),
        ),
        (
            "output derivative of order 2",
            Box::new(|f| unsafe { (f.api.fmi2GetRealOutputDerivatives)(f.c, &vr(output), 1, &2, &mut 0.0) }),
        ),
        (
            "output derivative of an input",
            Box::new(|f| unsafe { (f.api.fmi2GetRealOutputDerivatives)(f.c, &vr(input), 1, &1, &mut 0.0) }),
        ),
        (
            "unknown log category",
            Box::new(|f| {
                let c = CString::new("logNonsense").unwrap();
                let p = c.as_ptr();
                unsafe { (f.api.fmi2SetDebugLogging)(f.c, 1, 1, &p) }
            }),
        ),
    ];
    for (what, call) in cases {
        assert_eq!(fmu.reset(), OK);
        fmu.initialize();
        let before = fmu.get(&[output, input]).1;
        assert_eq!(call(&fmu), ERROR, "{}: {what}", model.identifier);
        let message = fmu.last_message();
        assert!(message.len() > 20, "{what}: message {message:?}");
        assert_eq!(fmu.get(&[output, input]).1, before, "{what}: the state changed");
    }
}

#[test]
fn non_finite_and_absurd_values_are_refused_naming_the_variable_and_range() {
    let mut cases = 0;
    for (model, v) in MODELS.iter().flat_map(|m| m.variables.iter().map(move |v| (*m, v))) {
        // Outputs, calculated parameters and locals are never settable (their refusal names no range).
        if matches!(v.causality, Causality::Output | Causality::CalculatedParameter | Causality::Local) {
            continue;
        }
        let watched = [names(model).input.0, "sigma", names(model).output];
        let absurd = v.max.unwrap() * 10.0 + 1.0;
        let values: Vec<f64> = match v.kind {
            Kind::Real => vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, absurd, -absurd - 1e300_f64.min(absurd)],
            Kind::Integer => vec![absurd.min(1e9), -1e9],
        };
        for value in values {
            let fmu = Fmu::of(api_for(model), model, "absurd");
            let (_, before) = {
                assert_eq!(fmu.enter(), OK);
                fmu.get(&watched)
            };
            assert_eq!(fmu.set(&[(v.name, value)]), ERROR, "{} = {value}", v.name);
            let message = fmu.last_message();
            assert!(message.contains(v.name), "{}: message {message:?} does not name it", v.name);
            assert!(message.contains('['), "{}: message {message:?} gives no range", v.name);
            assert_eq!(fmu.get(&watched).1, before, "{} = {value} changed the state", v.name);
            assert_eq!(fmu.reset(), OK);
            fmu.initialize();
            cases += 1;
        }
    }
    println!("absurd values: {cases} cases");
}

#[test]
fn communication_steps_must_be_positive_finite_and_contiguous() {
    for (tc, h) in
        [(0.0, 0.0), (0.0, -1e-3), (0.0, f64::NAN), (0.0, f64::INFINITY), (f64::NAN, 1e-3), (0.5, 1e-3), (-1e-3, 1e-3)]
    {
        for model in MODELS {
            let fmu = in_phase(model, StepComplete);
            let watched = [names(model).output, "theta_s"];
            let (_, before) = fmu.get(&watched);
            assert_eq!(fmu.step(tc + 1e-3, h), ERROR, "{}: tc = {tc}, h = {h}", model.identifier);
            assert!(fmu.last_message().contains("fmi2DoStep"), "{}", fmu.last_message());
            assert_eq!(fmu.get(&watched).1, before);
        }
    }
}

#[test]
fn hostile_but_finite_operation_never_returns_ok_with_non_finite_outputs() {
    let outputs = real_outputs();
    let cases: [(&str, &[(&str, f64)], &[(&str, f64)]); 6] = [
        ("omega_s jumps to 5000 rad/s", &[("F_y", 2000.0), ("e", 0.02)], &[("omega_s", 5000.0)]),
        ("largest load 1e6 N", &[], &[("F_y", 1e6), ("F_x", -1e6), ("F_z", 1e6)]),
        ("axial load unloads a row", &[("F_y", 500.0)], &[("F_z", 20000.0)]),
        ("P_n = 1 mm", &[("P_n", 1e-3), ("F_y", 2000.0)], &[("omega_s", 100.0)]),
        ("lightly damped, speed step", &[("sigma", 0.0), ("F_y", 2000.0)], &[("omega_s", 1000.0), ("F_y", -2000.0)]),
        ("no gravity, no load, clearance", &[("g", 0.0), ("P_n", 40e-6)], &[("F_x", 5.0)]),
    ];
    for (what, before_init, after_init) in cases {
        let fmu = Fmu::new(what);
        assert_eq!(fmu.set(before_init), OK, "{what}");
        fmu.initialize();
        assert_eq!(fmu.set(after_init), OK, "{what}");
        let mut t = 0.0;
        for _ in 0..50 {
            let status = fmu.step(t, 1e-3);
            let (get, values) = fmu.get_vrs(&outputs);
            if status == OK {
                assert_eq!(get, OK);
                assert!(values.iter().all(|v| v.is_finite()), "{what}: fmi2OK with non-finite outputs at t = {t}");
                t += 1e-3;
            } else {
                assert!(status == DISCARD || status == ERROR, "{what}: status {status}");
                assert!(!fmu.last_message().is_empty(), "{what}: refused without a message");
                break;
            }
        }
    }
}

#[test]
fn fmu_state_round_trips_continue_bit_identically_and_bad_blobs_are_refused() {
    let fmu = Fmu::new("state");
    assert_eq!(fmu.set(&[("sigma", 2.5e-5), ("e", 0.02), ("F_y", 2000.0), ("F_z", 40.0), ("omega_s", 50.0)]), OK);
    fmu.initialize();
    let outputs = real_outputs();
    let run = |f: &Fmu, t0: f64| -> Vec<u64> {
        let mut bits = Vec::new();
        for n in 0..40 {
            assert_eq!(f.step(t0 + n as f64 * 1e-3, 1e-3), OK);
            bits.extend(f.get_vrs(&outputs).1.iter().map(|v| v.to_bits()));
        }
        bits
    };
    run(&fmu, 0.0);
    let (s, state) = fmu.get_state();
    assert_eq!(s, OK);
    let first = run(&fmu, 0.04);
    assert_eq!(fmu.set_state(state), OK);
    assert_eq!(run(&fmu, 0.04), first, "get/set continues bit for bit");

    let bytes = fmu.serialize(state);
    let (s, restored) = fmu.deserialize(&bytes);
    assert_eq!(s, OK);
    assert_eq!(fmu.set_state(restored), OK);
    assert_eq!(run(&fmu, 0.04), first, "serialize/deserialize continues bit for bit");

    // Every single-byte corruption, truncation and a foreign layout version are refused.
    let mut refused = 0;
    for i in 0..bytes.len() {
        let mut bad = bytes.clone();
        bad[i] ^= 0x01;
        let (s, _) = fmu.deserialize(&bad);
        assert_eq!(s, ERROR, "corrupted byte {i} accepted");
        assert_eq!(fmu.set_state(state), OK, "SetFMUstate leads out of the error state");
        refused += 1;
    }
    for len in [0, 1, 8, bytes.len() / 2, bytes.len() - 1] {
        assert_eq!(fmu.deserialize(&bytes[..len]).0, ERROR, "truncated to {len}");
        assert_eq!(fmu.set_state(state), OK);
        refused += 1;
    }
    let mut foreign = bytes.clone();
    foreign[8] = 99; // layout version
    let n = foreign.len();
    let crc = crc32fast::hash(&foreign[..n - 4]).to_le_bytes();
    foreign[n - 4..].copy_from_slice(&crc);
    assert_eq!(fmu.deserialize(&foreign).0, ERROR);
    assert!(fmu.last_message().contains("version"), "{}", fmu.last_message());
    println!("bad blobs refused: {}", refused + 1);

    // Reset, then the same run from the start, gives the same outputs.
    assert_eq!(fmu.reset(), OK);
    assert_eq!(fmu.set(&[("sigma", 2.5e-5), ("e", 0.02), ("F_y", 2000.0), ("F_z", 40.0), ("omega_s", 50.0)]), OK);
    fmu.initialize();
    let again = run(&fmu, 0.0);
    let fresh = Fmu::new("fresh");
    assert_eq!(fresh.set(&[("sigma", 2.5e-5), ("e", 0.02), ("F_y", 2000.0), ("F_z", 40.0), ("omega_s", 50.0)]), OK);
    fresh.initialize();
    assert_eq!(run(&fresh, 0.0), again);
    // A state from another instance's pointer is refused.
    let (_, other) = fresh.get_state();
    assert_eq!(fmu.set_state(other), ERROR);
}

/// The same at communication steps of 1e-5 s, where most communication points lie inside
/// a step taken ahead and are read from its interpolant, and the integrator carries the
/// linearization of an earlier step for its W-steps; and at 1e-4 s, where each
/// communication point is stepped to: the state carries all of it, so a restored instance
/// continues bit for bit.
#[test]
fn fmu_state_round_trips_continue_bit_identically_inside_steps_taken_ahead() {
    round_trips_continue_bit_identically(1e-5, |evaluations, steps, points| {
        // Measured: 0.39 evaluations per communication point (4.2 before steps were taken
        // ahead), 14 steps for the 300 points.
        let per_point = evaluations / points;
        println!("1e-5 s: {per_point:.2} evaluations per communication point, {steps} steps");
        assert!(per_point < 1.5, "{per_point} evaluations per communication point: no step was taken ahead");
        assert!(steps < points / 4.0, "{steps} steps for {points} communication points");
    });
    round_trips_continue_bit_identically(1e-4, |evaluations, steps, points| {
        println!("1e-4 s: {:.2} evaluations per communication point, {steps} steps", evaluations / points);
    });
}

/// Runs sabb.fmu at communication step `h`, saves its state, runs 300 more points (the
/// work done there goes to `check`: evaluations, steps, points), and checks that the
/// state restored, and serialized and read back, continues bit for bit.
fn round_trips_continue_bit_identically(h: f64, check: impl Fn(f64, f64, f64)) {
    let fmu = Fmu::new("steps ahead");
    assert_eq!(fmu.set(&[("sigma", 0.0025), ("e", 0.02), ("F_y", 2000.0), ("F_z", 40.0), ("omega_s", 50.0)]), OK);
    fmu.initialize();
    let outputs = real_outputs();
    let points = 300;
    let run = |f: &Fmu, t0: f64| -> Vec<u64> {
        let mut bits = Vec::new();
        for n in 0..points {
            // The load set again unchanged: a changing one would start a transient at every
            // communication point, and neither would pay.
            assert_eq!(f.set(&[("F_y", 2000.0)]), OK);
            assert_eq!(f.step(t0 + n as f64 * h, h), OK);
            bits.extend(f.get_vrs(&outputs).1.iter().map(|v| v.to_bits()));
        }
        bits
    };
    // Saved at a communication point that is not the end of a step (0.0031 s at 1e-5 s:
    // the steps are about 1e-4 s long).
    run(&fmu, 0.0);
    assert_eq!(fmu.step(points as f64 * h, h), OK);
    let t0 = (points + 1) as f64 * h;
    let counts = |f: &Fmu| f.get(&["solver_rhs_evaluations", "solver_steps"]).1;
    let (s, state) = fmu.get_state();
    assert_eq!(s, OK);
    let start = counts(&fmu);
    let first = run(&fmu, t0);
    let end = counts(&fmu);
    check(end[0] - start[0], end[1] - start[1], points as f64);
    assert_eq!(fmu.set_state(state), OK);
    assert_eq!(run(&fmu, t0), first, "get/set continues bit for bit");
    let (s, restored) = fmu.deserialize(&fmu.serialize(state));
    assert_eq!(s, OK);
    assert_eq!(fmu.set_state(restored), OK);
    assert_eq!(run(&fmu, t0), first, "serialize/deserialize continues bit for bit");
}

fn scenario(name: &str, seed: u64) -> Vec<u64> {
    let fmu = Fmu::new(name);
    let fy = 1000.0 + 100.0 * seed as f64;
    assert_eq!(
        fmu.set(&[("sigma", 2.5e-5), ("e", 0.02), ("P_irw", 1e-6), ("N_irw", 7.0), ("F_y", fy), ("omega_s", 50.0)]),
        OK
    );
    fmu.initialize();
    let outputs = real_outputs();
    let mut bits = Vec::new();
    for n in 0..100 {
        assert_eq!(fmu.step(n as f64 * 1e-3, 1e-3), OK);
        bits.extend(fmu.get_vrs(&outputs).1.iter().map(|v| v.to_bits()));
    }
    bits
}

#[test]
fn eight_threads_give_the_serial_results_bit_for_bit() {
    let serial: Vec<Vec<u64>> = (0..8).map(|i| scenario("serial", i)).collect();
    let threads: Vec<_> = (0..8).map(|i| std::thread::spawn(move || scenario("thread", i))).collect();
    for (i, t) in threads.into_iter().enumerate() {
        assert_eq!(t.join().unwrap(), serial[i], "thread {i}");
    }
}

#[test]
fn interleaved_instances_do_not_disturb_each_other() {
    let alone = scenario("alone", 3);
    let a = Fmu::new("a");
    let b = Fmu::new("b");
    for (f, fy) in [(&a, 1300.0), (&b, 5000.0)] {
        assert_eq!(
            f.set(&[("sigma", 2.5e-5), ("e", 0.02), ("P_irw", 1e-6), ("N_irw", 7.0), ("F_y", fy), ("omega_s", 50.0)]),
            OK
        );
        f.initialize();
    }
    let outputs = real_outputs();
    let mut bits = Vec::new();
    for n in 0..100 {
        assert_eq!(b.step(n as f64 * 1e-3, 1e-3), OK);
        assert_eq!(a.step(n as f64 * 1e-3, 1e-3), OK);
        bits.extend(a.get_vrs(&outputs).1.iter().map(|v| v.to_bits()));
        b.get_vrs(&outputs);
    }
    assert_eq!(bits, alone);
}

#[test]
fn output_derivatives_match_the_trajectory() {
    let fmu = Fmu::new("derivatives");
    assert_eq!(fmu.set(&[("sigma", 2.5e-5), ("e", 0.02), ("F_y", 2000.0), ("F_z", 40.0), ("omega_s", 50.0)]), OK);
    unsafe { assert_eq!((fmu.api.fmi2SetupExperiment)(fmu.c, 1, 1e-12, 0.0, 0, 0.0), OK) };
    assert_eq!(fmu.enter(), OK);
    assert_eq!(fmu.exit(), OK);
    let names = ["delta_y", "v_y", "a_y", "Fb_y", "kt_y", "theta_s", "omega_c"];
    let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    // The 1.5 kHz modes make the trapezoid rule need a short step; the tight tolerance
    // keeps the integration error of the difference below it.
    let h = 1e-6;
    let mut t = 0.0;
    for _ in 0..20 {
        assert_eq!(fmu.step(t, 1e-3), OK);
        t += 1e-3;
    }
    let derivative = |f: &Fmu| {
        let mut d = vec![0.0; vrs.len()];
        let orders = vec![1; vrs.len()];
        assert_eq!(
            unsafe {
                (f.api.fmi2GetRealOutputDerivatives)(f.c, vrs.as_ptr(), vrs.len(), orders.as_ptr(), d.as_mut_ptr())
            },
            OK
        );
        d
    };
    let d0 = derivative(&fmu);
    let (_, before) = fmu.get_vrs(&vrs);
    assert_eq!(fmu.step(t, h), OK);
    let (_, after) = fmu.get_vrs(&vrs);
    let d1 = derivative(&fmu);
    for i in 0..names.len() {
        let secant = (after[i] - before[i]) / h;
        let mean = 0.5 * (d0[i] + d1[i]);
        let scale = mean.abs().max(secant.abs()).max(1e-12);
        assert!((secant - mean).abs() <= 1e-2 * scale, "d{}/dt: {mean:e} against the secant {secant:e}", names[i]);
    }
}

#[test]
fn the_experiment_tolerance_drives_the_integrator() {
    let work = |tolerance: f64| {
        let fmu = Fmu::new("tolerance");
        assert_eq!(fmu.set(&[("F_y", 2000.0), ("F_z", 40.0), ("e", 0.02), ("omega_s", 50.0)]), OK);
        unsafe { assert_eq!((fmu.api.fmi2SetupExperiment)(fmu.c, 1, tolerance, 0.0, 0, 0.0), OK) };
        assert_eq!(fmu.enter(), OK);
        assert_eq!(fmu.exit(), OK);
        for n in 0..100 {
            assert_eq!(fmu.step(n as f64 * 1e-3, 1e-3), OK);
        }
        fmu.get(&["solver_rhs_evaluations"]).1[0]
    };
    let (loose, default_, tight) = (work(1e-4), work(sabb::simulation::DEFAULT_TOLERANCE), work(1e-9));
    assert!(loose < default_ && default_ < tight, "RHS evaluations {loose} {default_} {tight}");
    // No tolerance given: the default.
    let fmu = Fmu::new("no tolerance");
    assert_eq!(fmu.set(&[("F_y", 2000.0), ("F_z", 40.0), ("e", 0.02), ("omega_s", 50.0)]), OK);
    fmu.initialize();
    for n in 0..100 {
        assert_eq!(fmu.step(n as f64 * 1e-3, 1e-3), OK);
    }
    assert_eq!(fmu.get(&["solver_rhs_evaluations"]).1[0], default_);
}

#[test]
fn setup_experiment_adjusts_an_unusable_tolerance_and_refuses_garbage() {
    let warn = fmi_sys::fmi2::fmi2Status_fmi2Warning;
    for (tolerance, expected) in
        [(0.0, warn), (-1.0, warn), (1.0, warn), (1e-20, warn), (f64::INFINITY, warn), (1e-6, OK), (f64::NAN, ERROR)]
    {
        let fmu = Fmu::new("tolerance");
        let s = unsafe { (fmu.api.fmi2SetupExperiment)(fmu.c, 1, tolerance, 0.0, 0, 0.0) };
        assert_eq!(s, expected, "tolerance {tolerance}");
        if expected != OK {
            assert!(fmu.last_message().contains("tolerance"), "{}", fmu.last_message());
        }
        if expected == warn {
            assert_eq!(fmu.enter(), OK);
            assert_eq!(fmu.exit(), OK);
            assert_eq!(fmu.step(0.0, 1e-3), OK);
        }
    }
    for (start, stop) in [(f64::NAN, 1.0), (1.0, 0.5), (0.0, f64::INFINITY)] {
        let fmu = Fmu::new("times");
        assert_eq!(
            unsafe { (fmu.api.fmi2SetupExperiment)(fmu.c, 0, 0.0, start, 1, stop) },
            ERROR,
            "start {start}, stop {stop}"
        );
    }
}

/// The defect parameters' promise: at their range limits, alone and
/// together, on either race and with either profile, an FMU either refuses (with a
/// message) or gives finite outputs. The limits are read from the variable table.
#[test]
fn spall_parameters_at_their_range_limits_never_give_non_finite_outputs_with_ok() {
    for model in MODELS {
        let limits = |name: &str| {
            let v = model.variable(name);
            [v.min.unwrap(), v.max.unwrap()]
        };
        let element = model.identifier != "sabb";
        let mut runs = 0;
        for race in ["or", "ir"] {
            let name = |what: &str| format!("spall_{race}_{what}");
            for depth in [limits(&name("depth"))[1], 0.5 * 9.525e-3, 1e-9] {
                for width in limits(&name("width")) {
                    for position in limits(&name("position")) {
                        for profile in limits("spall_profile") {
                            for row in limits(&name("row")) {
                                let fmu = Fmu::of(api_for(model), model, "spall limits");
                                // The depth last: a refusal ends the instance (fmi2Error).
                                let settings = [
                                    (name("width"), width),
                                    (name("position"), position),
                                    (name("row"), row),
                                    ("spall_profile".to_string(), profile),
                                    (name("depth"), depth),
                                ];
                                let pairs: Vec<(&str, f64)> = settings.iter().map(|(n, v)| (n.as_str(), *v)).collect();
                                let set = fmu.set(&pairs);
                                if set != OK {
                                    // A depth beyond the ball radius: refused, and said why.
                                    assert_eq!(set, ERROR, "{pairs:?}");
                                    assert!(depth > 0.5 * 9.525e-3, "{pairs:?}: {}", fmu.last_message());
                                    assert!(fmu.last_message().contains(&name("depth")), "{}", fmu.last_message());
                                    continue;
                                }
                                fmu.initialize();
                                runs += 1;
                                let load: &[(&str, f64)] = if element {
                                    &[("delta_y", 20e-6), ("delta_z", 3e-6), ("v_y", 1e-3), ("omega_s", 5000.0)]
                                } else {
                                    &[("F_y", 2000.0), ("F_z", 40.0), ("omega_s", 5000.0)]
                                };
                                assert_eq!(fmu.set(load), OK);
                                let outputs = model.real_outputs();
                                let mut t = 0.0;
                                for _ in 0..20 {
                                    let status = fmu.step(t, 1e-3);
                                    if status != OK {
                                        assert!(status == DISCARD || status == ERROR, "{pairs:?}: status {status}");
                                        assert!(!fmu.last_message().is_empty(), "{pairs:?}: refused without a message");
                                        break;
                                    }
                                    let (get, values) = fmu.get_vrs(&outputs);
                                    assert_eq!(get, OK);
                                    assert!(
                                        values.iter().all(|v| v.is_finite()),
                                        "{}: {pairs:?}: fmi2OK with non-finite outputs at t = {t}",
                                        model.identifier
                                    );
                                    t += 1e-3;
                                }
                            }
                        }
                    }
                }
            }
        }
        assert!(runs >= 32, "{}: only {runs} runs got past initialization", model.identifier);
    }
}
