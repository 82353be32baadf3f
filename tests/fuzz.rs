//! Random call sequences with random values through the C ABI of both FMUs, as
//! co-simulation and as model exchange (proptest), checking what must hold whatever a
//! master or a host integrator does: no crash, no fmi2Fatal, never fmi2OK with a
//! non-finite output or derivative, every fmi2Error explained, and fmi2Reset always
//! recovers. The calls of both interfaces are drawn on instances of both.
//!
//! The test suite runs a short campaign plus the corpus in tests/fuzz_corpus/; the long
//! run is `SABB_FUZZ_SECONDS=600 cargo test --release --test fuzz -- --nocapture`
//! (scripts/fuzz.sh).

mod abi;

use std::ptr::{null, null_mut};

use abi::*;
use fmi_sys::fmi2::*;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

#[derive(Clone, Debug)]
enum Call {
    Setup(f64, f64),
    Enter,
    Exit,
    Terminate,
    Reset,
    SetReal(u32, f64),
    SetInteger(u32, i32),
    GetReal(u32),
    GetInteger(u32),
    Derivative(u32, i32, f64),
    OutputDerivative(u32, i32),
    DoStep(f64, f64),
    StepOn(f64),
    SaveState,
    RestoreState,
    Roundtrip(usize),
    Logging(bool),
    Status(u32),
    NullGet,
    Directional(u32, u32, f64),
    // Model exchange.
    EnterEventMode,
    NewDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    SetTime(f64),
    /// State k moved by the value.
    SetState(usize, f64),
    /// States and derivatives read, then one explicit Euler step of h taken by the host.
    EulerStep(f64),
    GetIndicators,
    GetNominals,
    /// A state vector of the wrong length.
    WrongLength(usize),
}

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -3000.0..3000.0f64,
        2 => -1e-3..1e-3f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-0.0),
        1 => (0u32..12).prop_map(|k| 10f64.powi(k as i32 - 9)),
    ]
}

fn call() -> impl Strategy<Value = Call> {
    let vr = 0u32..70;
    prop_oneof![
        1 => (value(), value()).prop_map(|(a, b)| Call::Setup(a, b)),
        1 => Just(Call::Enter),
        1 => Just(Call::Exit),
        1 => Just(Call::Terminate),
        1 => Just(Call::Reset),
        3 => (vr.clone(), value()).prop_map(|(v, x)| Call::SetReal(v, x)),
        1 => (vr.clone(), -5i32..300).prop_map(|(v, x)| Call::SetInteger(v, x)),
        // Every integrator, often enough to matter (a random integer rarely is one).
        1 => (-1i32..4).prop_map(|x| Call::SetInteger(sabb::fmi::variables::vr::SOLVER, x)),
        2 => vr.clone().prop_map(Call::GetReal),
        1 => vr.clone().prop_map(Call::GetInteger),
        1 => (vr.clone(), -1i32..3, value()).prop_map(|(v, o, x)| Call::Derivative(v, o, x)),
        1 => (vr.clone(), -1i32..3).prop_map(|(v, o)| Call::OutputDerivative(v, o)),
        1 => (value(), value()).prop_map(|(t, h)| Call::DoStep(t, h)),
        4 => prop_oneof![Just(1e-3), Just(1e-2), Just(1e-5), 1e-6..0.05f64].prop_map(Call::StepOn),
        1 => Just(Call::SaveState),
        1 => Just(Call::RestoreState),
        1 => (0usize..400).prop_map(Call::Roundtrip),
        1 => any::<bool>().prop_map(Call::Logging),
        1 => (0u32..6).prop_map(Call::Status),
        1 => Just(Call::NullGet),
        1 => (vr.clone(), vr.clone(), value()).prop_map(|(u, k, x)| Call::Directional(u, k, x)),
        1 => Just(Call::EnterEventMode),
        1 => Just(Call::NewDiscreteStates),
        1 => Just(Call::EnterContinuousTimeMode),
        1 => Just(Call::CompletedIntegratorStep),
        1 => value().prop_map(Call::SetTime),
        2 => (0usize..7, value()).prop_map(|(k, x)| Call::SetState(k, x)),
        4 => prop_oneof![Just(1e-6), Just(1e-5), 1e-7..1e-3f64].prop_map(Call::EulerStep),
        1 => Just(Call::GetIndicators),
        1 => Just(Call::GetNominals),
        1 => (0usize..9).prop_map(Call::WrongLength),
    ]
}

/// Runs a sequence on a fresh instance of `model`; returns the number of calls made.
/// The number of continuous states of `model`.
fn nx(model: &Model) -> usize {
    if model.identifier == "sabb" {
        7
    } else {
        1
    }
}

fn execute(model: &'static Model, kind: fmi2Type, calls: &[Call]) -> Result<usize, TestCaseError> {
    let f = Fmu::of_type(api_for(model), model, "fuzz", kind);
    let api = f.api;
    let n = nx(model);
    let mut info: fmi2EventInfo = unsafe { std::mem::zeroed() };
    let (mut x, mut dx, mut z) = ([0.0; 8], [0.0; 8], [0.0; 4]);
    let outputs = model.real_outputs();
    let mut saved: fmi2FMUstate = null_mut();
    let mut made = 0;
    for c in calls {
        let before = f.log.messages.lock().unwrap().len();
        let status = unsafe {
            match c {
                Call::Setup(tol, t0) => (api.fmi2SetupExperiment)(f.c, 1, tol.abs(), *t0, 0, 0.0),
                Call::Enter => f.enter(),
                Call::Exit => f.exit(),
                Call::Terminate => (api.fmi2Terminate)(f.c),
                Call::Reset => f.reset(),
                Call::SetReal(v, x) => (api.fmi2SetReal)(f.c, v, 1, x),
                Call::SetInteger(v, x) => (api.fmi2SetInteger)(f.c, v, 1, x),
                Call::GetReal(v) => {
                    let mut x = 0.0;
                    (api.fmi2GetReal)(f.c, v, 1, &mut x)
                }
                Call::GetInteger(v) => {
                    let mut x = 0;
                    (api.fmi2GetInteger)(f.c, v, 1, &mut x)
                }
                Call::Derivative(v, o, x) => (api.fmi2SetRealInputDerivatives)(f.c, v, 1, o, x),
                Call::OutputDerivative(v, o) => {
                    let mut x = 0.0;
                    (api.fmi2GetRealOutputDerivatives)(f.c, v, 1, o, &mut x)
                }
                Call::DoStep(t, h) => f.step(*t, *h),
                Call::StepOn(h) => {
                    let mut t = 0.0;
                    (api.fmi2GetRealStatus)(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t);
                    let s = f.step(t, *h);
                    if s == OK {
                        let (g, values) = f.get_vrs(&outputs);
                        prop_assert_eq!(g, OK);
                        prop_assert!(
                            values.iter().all(|v| v.is_finite()),
                            "fmi2OK step with non-finite outputs: {:?}",
                            values
                        );
                    }
                    s
                }
                Call::SaveState => (api.fmi2GetFMUstate)(f.c, &mut saved),
                Call::RestoreState => {
                    if saved.is_null() {
                        (api.fmi2SetFMUstate)(f.c, null_mut())
                    } else {
                        (api.fmi2SetFMUstate)(f.c, saved)
                    }
                }
                Call::Roundtrip(flip) => {
                    if saved.is_null() {
                        OK
                    } else {
                        let mut bytes = f.serialize(saved);
                        let corrupt = *flip < bytes.len();
                        if corrupt {
                            bytes[*flip] ^= 0x10;
                        }
                        let (s, state) = f.deserialize(&bytes);
                        if corrupt {
                            prop_assert_eq!(s, ERROR, "a corrupted state was accepted");
                        } else if s == OK {
                            let mut st = state;
                            (api.fmi2FreeFMUstate)(f.c, &mut st);
                        }
                        s
                    }
                }
                Call::Logging(on) => (api.fmi2SetDebugLogging)(f.c, *on as i32, 0, null()),
                Call::Status(kind) => {
                    let mut t = 0.0;
                    (api.fmi2GetRealStatus)(f.c, *kind, &mut t)
                }
                Call::NullGet => (api.fmi2GetReal)(f.c, null(), 3, null_mut()),
                Call::Directional(unknown, known, seed) => {
                    let mut x = 0.0;
                    let s = (api.fmi2GetDirectionalDerivative)(f.c, unknown, 1, known, 1, seed, &mut x);
                    if s == OK {
                        prop_assert!(x.is_finite() || !seed.is_finite(), "fmi2OK with a non-finite derivative {}", x);
                    }
                    s
                }
                Call::EnterEventMode => (api.fmi2EnterEventMode)(f.c),
                Call::NewDiscreteStates => (api.fmi2NewDiscreteStates)(f.c, &mut info),
                Call::EnterContinuousTimeMode => (api.fmi2EnterContinuousTimeMode)(f.c),
                Call::CompletedIntegratorStep => {
                    let (mut enter, mut terminate) = (0, 0);
                    (api.fmi2CompletedIntegratorStep)(f.c, 1, &mut enter, &mut terminate)
                }
                Call::SetTime(t) => (api.fmi2SetTime)(f.c, *t),
                Call::SetState(k, value) => {
                    let s = (api.fmi2GetContinuousStates)(f.c, x.as_mut_ptr(), n);
                    if s != OK {
                        s
                    } else {
                        x[k % n] += value;
                        (api.fmi2SetContinuousStates)(f.c, x.as_ptr(), n)
                    }
                }
                Call::EulerStep(h) => {
                    let mut s = (api.fmi2GetContinuousStates)(f.c, x.as_mut_ptr(), n);
                    if s == OK {
                        s = (api.fmi2GetDerivatives)(f.c, dx.as_mut_ptr(), n);
                    }
                    if s == OK {
                        prop_assert!(dx[..n].iter().all(|d| d.is_finite()), "fmi2OK with derivatives {:?}", &dx[..n]);
                        for k in 0..n {
                            x[k] += h * dx[k];
                        }
                        // A host's step that overflows is the host's affair: the FMU refuses it.
                        s = (api.fmi2SetContinuousStates)(f.c, x.as_ptr(), n);
                    }
                    s
                }
                Call::GetIndicators => {
                    let s = (api.fmi2GetEventIndicators)(f.c, z.as_mut_ptr(), 4);
                    if s == OK {
                        prop_assert!(z.iter().all(|v| v.is_finite()), "fmi2OK with indicators {:?}", z);
                    }
                    s
                }
                Call::GetNominals => (api.fmi2GetNominalsOfContinuousStates)(f.c, x.as_mut_ptr(), n),
                Call::WrongLength(m) => {
                    let s = (api.fmi2GetDerivatives)(f.c, dx.as_mut_ptr(), *m);
                    if *m != n {
                        prop_assert!(s != OK, "fmi2GetDerivatives took nx = {}", m);
                    }
                    s
                }
            }
        };
        made += 1;
        prop_assert!(status <= fmi2Status_fmi2Error, "{:?} returned {}", c, status);
        if status == ERROR {
            let logged = f.log.messages.lock().unwrap().len();
            prop_assert!(logged > before, "{:?} returned fmi2Error without a message", c);
        }
    }
    // Whatever happened, reset recovers the instance.
    prop_assert_eq!(f.reset(), OK);
    f.initialize();
    if kind == fmi2Type_fmi2ModelExchange {
        unsafe {
            prop_assert_eq!((api.fmi2NewDiscreteStates)(f.c, &mut info), OK);
            prop_assert_eq!((api.fmi2EnterContinuousTimeMode)(f.c), OK);
            prop_assert_eq!((api.fmi2GetDerivatives)(f.c, dx.as_mut_ptr(), n), OK);
        }
    } else {
        prop_assert_eq!(f.step(0.0, 1e-3), OK);
    }
    if !saved.is_null() {
        unsafe { (api.fmi2FreeFMUstate)(f.c, &mut saved) };
    }
    Ok(made + 4)
}

/// Runs `cases` random sequences per round, a new reproducible seed each round, for one
/// round or until `seconds` have passed; returns (sequences, calls).
fn campaign(cases: u32, seconds: Option<f64>) -> (u64, u64) {
    let strategy = proptest::collection::vec(call(), 1..60);
    let start = std::time::Instant::now();
    let (mut sequences, mut calls) = (0u64, 0u64);
    for round in 0u64.. {
        let mut seed = [0u8; 32];
        seed[..8].copy_from_slice(&round.to_le_bytes());
        let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &seed);
        let mut runner =
            TestRunner::new_with_rng(Config { cases, failure_persistence: None, ..Config::default() }, rng);
        let counter = std::cell::Cell::new(0u64);
        let made = std::cell::Cell::new(0u64);
        let model: &'static Model = if round % 2 == 0 { &SABB } else { &ELEMENT };
        let kind = if round % 4 < 2 { fmi2Type_fmi2CoSimulation } else { fmi2Type_fmi2ModelExchange };
        runner
            .run(&strategy, |seq| {
                let n = execute(model, kind, &seq)?;
                counter.set(counter.get() + 1);
                made.set(made.get() + n as u64);
                Ok(())
            })
            .unwrap_or_else(|e| panic!("fuzz failure in round {round}: {e}"));
        sequences += counter.get();
        calls += made.get();
        // Four rounds at least: sabb.fmu, then sabb_element.fmu, as co-simulation, then
        // as model exchange.
        match seconds {
            Some(s) if start.elapsed().as_secs_f64() < s => continue,
            _ if round < 3 => continue,
            _ => break,
        }
    }
    (sequences, calls)
}

#[test]
fn random_call_sequences_keep_every_promise() {
    let seconds = std::env::var("SABB_FUZZ_SECONDS").ok().and_then(|s| s.parse().ok());
    let (sequences, calls) = campaign(2000, seconds);
    println!("fuzz: {sequences} sequences, {calls} calls, 0 failures");
}

fn parse(line: &str) -> Option<Call> {
    let mut w = line.split_whitespace();
    let name = w.next()?;
    let mut num = || -> f64 { w.next().map(|s| s.parse().unwrap()).unwrap_or(0.0) };
    Some(match name {
        "setup" => Call::Setup(num(), num()),
        "enter" => Call::Enter,
        "exit" => Call::Exit,
        "terminate" => Call::Terminate,
        "reset" => Call::Reset,
        "set_real" => Call::SetReal(num() as u32, num()),
        "set_integer" => Call::SetInteger(num() as u32, num() as i32),
        "get_real" => Call::GetReal(num() as u32),
        "get_integer" => Call::GetInteger(num() as u32),
        "derivative" => Call::Derivative(num() as u32, num() as i32, num()),
        "output_derivative" => Call::OutputDerivative(num() as u32, num() as i32),
        "do_step" => Call::DoStep(num(), num()),
        "step_on" => Call::StepOn(num()),
        "save" => Call::SaveState,
        "restore" => Call::RestoreState,
        "roundtrip" => Call::Roundtrip(num() as usize),
        "logging" => Call::Logging(num() != 0.0),
        "status" => Call::Status(num() as u32),
        "null_get" => Call::NullGet,
        "directional" => Call::Directional(num() as u32, num() as u32, num()),
        "enter_event_mode" => Call::EnterEventMode,
        "new_discrete_states" => Call::NewDiscreteStates,
        "enter_continuous_time_mode" => Call::EnterContinuousTimeMode,
        "completed_integrator_step" => Call::CompletedIntegratorStep,
        "set_time" => Call::SetTime(num()),
        "set_state" => Call::SetState(num() as usize, num()),
        "euler_step" => Call::EulerStep(num()),
        "get_indicators" => Call::GetIndicators,
        "get_nominals" => Call::GetNominals,
        "wrong_length" => Call::WrongLength(num() as usize),
        other => panic!("unknown corpus call {other}"),
    })
}

#[test]
fn the_corpus_replays_cleanly() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_corpus");
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 5, "the corpus should hold at least five sequences");
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        let calls: Vec<Call> =
            text.lines().filter(|l| !l.trim().is_empty() && !l.starts_with('#')).filter_map(parse).collect();
        for model in [&SABB, &ELEMENT] {
            for kind in [fmi2Type_fmi2CoSimulation, fmi2Type_fmi2ModelExchange] {
                execute(model, kind, &calls)
                    .unwrap_or_else(|e| panic!("{} on {} ({kind}): {e}", file.display(), model.identifier));
            }
        }
    }
}
