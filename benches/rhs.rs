//! Criterion benchmark of one right-hand-side evaluation (contact forces + equations of
//! motion) against the number of balls: `cargo bench --bench rhs`.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use nalgebra::Vector3;
use sabb::bearing::dynamics::{shaft_angle, state};
use sabb::bearing::{Bearing, BearingParams, Inputs};

fn rhs(c: &mut Criterion) {
    let mut group = c.benchmark_group("rhs");
    for n_b in [7usize, 11, 20, 40, 80] {
        let b = Bearing::new(BearingParams { n_b, p_irw: 2e-6, n_irw: 7, e: 0.02, ..Default::default() });
        let u = Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: 50.0 };
        let q = b.static_equilibrium(0.0, &u).unwrap().displacement;
        let y = state(q, Vector3::new(1e-4, -1e-4, 1e-5), 0.3);
        group.throughput(Throughput::Elements(2 * n_b as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n_b), &y, |bench, y| {
            bench.iter(|| {
                // The angles of θ_s are part of one right-hand side, as in the integrators.
                let y = black_box(y);
                b.state_derivative(y, black_box(&u), &b.angles(shaft_angle(y)))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, rhs);
criterion_main!(benches);
