//! The accuracy measure of BENCHMARKS.md, max|x − x_ref| / std(x_ref): one
//! definition for the benches, the examples and the tests.

/// The standard deviation of `x` (of all of it, not a sample estimate).
pub fn spread(x: &[f64]) -> f64 {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}

/// max|x − x_ref| / std(x_ref) over samples of a run and of its reference at the same times.
pub fn relative_error(x: &[f64], reference: &[f64]) -> f64 {
    assert_eq!(x.len(), reference.len(), "a run and its reference sampled alike");
    x.iter().zip(reference).map(|(a, r)| (a - r).abs()).fold(0.0, f64::max) / spread(reference)
}
