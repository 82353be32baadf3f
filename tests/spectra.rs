//! The characteristic frequencies the paper reports (docs/model.md §10) appear as
//! lines in the acceleration spectra: ω_s = 50 rad/s, e = 20 mm,
//! F = (0, 8000, 1000) N, 5 s simulated, the first second discarded.

use std::f64::consts::PI;

use nalgebra::Vector3;
use rustfft::{num_complex::Complex, FftPlanner};
use sabb::bearing::{Bearing, BearingParams, Inputs};
use sabb::simulation::{Simulation, SolverSettings};

const OMEGA_S: f64 = 50.0;
const DT: f64 = 1e-3;

/// Amplitude spectra of a_x, a_y, a_z over the last 4 s (Hann window), and the bin width (Hz).
fn spectra(params: BearingParams) -> ([Vec<f64>; 3], f64) {
    let f = Vector3::new(0.0, 8000.0, 1000.0);
    let mut sim =
        Simulation::at_equilibrium(params, Inputs { force: f, omega_s: 0.0 }, SolverSettings::default(), 0.0).unwrap();
    sim.set_inputs(Inputs { force: f, omega_s: OMEGA_S }, Inputs::default());
    let mut series: [Vec<f64>; 3] = Default::default();
    for i in 0..5000 {
        sim.advance(DT).unwrap();
        if i >= 1000 {
            let a = sim.outputs().acceleration;
            for axis in 0..3 {
                series[axis].push(a[axis]);
            }
        }
    }
    let n = series[0].len();
    let fft = FftPlanner::new().plan_fft_forward(n);
    let spectra = series.map(|s| {
        let mean = s.iter().sum::<f64>() / n as f64;
        // Hann window: the lines stand clear of the leakage of their neighbours.
        let hann = |i: usize| 0.5 - 0.5 * (2.0 * PI * i as f64 / n as f64).cos();
        let mut buf: Vec<Complex<f64>> =
            s.iter().enumerate().map(|(i, v)| Complex::new((v - mean) * hann(i), 0.0)).collect();
        fft.process(&mut buf);
        buf[..n / 2].iter().map(|c| c.norm()).collect::<Vec<f64>>()
    });
    (spectra, 1.0 / (n as f64 * DT))
}

/// Whether the spectrum has a local maximum within one bin of `hz` that stands
/// at least `prominence` times above the median of the surrounding ±5 Hz.
fn has_line(spectrum: &[f64], df: f64, hz: f64, prominence: f64) -> bool {
    let centre = (hz / df).round() as usize;
    let neighbourhood = (5.0 / df) as usize;
    let mut around: Vec<f64> = spectrum[centre - neighbourhood..=centre + neighbourhood].to_vec();
    around.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let background = around[around.len() / 2];
    (centre - 1..=centre + 1).any(|i| {
        spectrum[i] > spectrum[i - 1] && spectrum[i] >= spectrum[i + 1] && spectrum[i] >= prominence * background
    })
}

fn params(n_b: usize) -> BearingParams {
    BearingParams { n_b, e: 0.02, ..Default::default() }
}

fn cage(n_b: usize) -> f64 {
    Bearing::new(params(n_b)).cage_speed(OMEGA_S)
}

fn assert_lines(label: &str, spectra: &[Vec<f64>; 3], df: f64, axes: &[usize], lines: &[(&str, f64)]) {
    for &(name, hz) in lines {
        let found = axes.iter().any(|&a| has_line(&spectra[a], df, hz, 3.0));
        assert!(found, "{label}: no {name} line at {hz:.2} Hz in axes {axes:?}");
    }
}

#[test]
fn ball_passage_line_for_11_to_14_balls() {
    for (n_b, paper_hz) in [(11, 34.9), (12, 38.0), (13, 41.2), (14, 44.4)] {
        let hz = cage(n_b) * n_b as f64 / (2.0 * PI);
        assert!((hz - paper_hz).abs() < 0.1, "N_b = {n_b}: {hz} Hz against the paper's {paper_hz}");
        let (s, df) = spectra(params(n_b));
        assert_lines(
            &format!("N_b = {n_b}"),
            &s,
            df,
            &[0, 1, 2],
            &[("ball passage", hz), ("shaft rotation", OMEGA_S / (2.0 * PI))],
        );
    }
}

#[test]
fn inner_wave_passage_and_sidebands() {
    let w_c = cage(11);
    for (n_irw, paper_hz) in [(7, 55.7), (5, 39.8)] {
        let hz = OMEGA_S * n_irw as f64 / (2.0 * PI);
        assert!((hz - paper_hz).abs() < 0.05);
        let (s, df) = spectra(BearingParams { p_irw: 1e-6, n_irw, ..params(11) });
        let mut lines = vec![("inner wave passage", hz)];
        if n_irw == 7 {
            lines.extend([
                ("ball passage − shaft", (w_c * 11.0 - OMEGA_S) / (2.0 * PI)),
                ("ball passage + shaft", (w_c * 11.0 + OMEGA_S) / (2.0 * PI)),
                ("wave passage − shaft", (OMEGA_S * 7.0 - OMEGA_S) / (2.0 * PI)),
                ("wave passage + shaft", (OMEGA_S * 7.0 + OMEGA_S) / (2.0 * PI)),
            ]);
        }
        assert_lines(&format!("N_irw = {n_irw}"), &s, df, &[0, 1, 2], &lines);
    }
}

#[test]
fn waviness_with_as_many_or_twice_as_many_lobes_as_balls() {
    let w_c = cage(11);
    let (s, df) = spectra(BearingParams { p_irw: 1e-6, n_irw: 11, ..params(11) });
    let hz = (OMEGA_S - w_c) * 11.0 / (2.0 * PI);
    assert!((hz - 52.6).abs() < 0.05);
    assert_lines("N_irw = 11", &s, df, &[2], &[("(ω_s − ω_c)·N_irw", hz)]);
    let (s, df) = spectra(BearingParams { p_irw: 1e-6, n_irw: 22, ..params(11) });
    let hz = (OMEGA_S - w_c) * 22.0 / (2.0 * PI);
    assert!((hz - 105.3).abs() < 0.05);
    assert_lines("N_irw = 22", &s, df, &[1], &[("(ω_s − ω_c)·N_irw", hz)]);
    assert_lines("N_irw = 22", &s, df, &[2], &[("(ω_s − ω_c)·N_irw", hz)]);
    assert_lines(
        "N_irw = 22",
        &s,
        df,
        &[0],
        &[("sideband −ω_s", hz - OMEGA_S / (2.0 * PI)), ("sideband +ω_s", hz + OMEGA_S / (2.0 * PI))],
    );
}

#[test]
fn outer_waviness_makes_no_wave_passage_line() {
    let hz = OMEGA_S * 7.0 / (2.0 * PI);
    let (inner, df) = spectra(BearingParams { p_irw: 1e-6, n_irw: 7, ..params(11) });
    assert!(has_line(&inner[2], df, hz, 3.0), "control: inner waviness shows the 55.7 Hz line");
    let (outer, df) = spectra(BearingParams { p_orw: 1e-6, n_orw: 7, ..params(11) });
    for axis in 0..3 {
        assert!(!has_line(&outer[axis], df, hz, 3.0), "outer waviness made a line at {hz:.2} Hz in axis {axis}");
    }
}
