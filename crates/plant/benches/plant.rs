//! One 1 ms plant period at NE = 1, 2, 4, 8, by RK4 (automatic substeps)
//! and by the default generalized-α, on the scenarios' arm (Table 1,
//! joint-rate hub 3) at the helix's start with the joints moving and the
//! static gravity torque held.
//!
//! Run: `cargo bench -p flexloop-plant --bench plant`. Each sample steps a
//! fresh copy of the same started plant (the copy is not timed), so every
//! iteration does the same work. Figures: docs/control.md.

use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use flexloop_plant::Integrator;
use std::hint::black_box;

#[path = "support/started.rs"]
mod started;
use started::started;
use std::time::Duration;

fn period_sized<const NE: usize, const D: usize, const N: usize>(c: &mut Criterion) {
    let mut group = c.benchmark_group("plant/period_1ms");
    if NE >= 8 {
        // RK4 at NE = 8 takes tens of ms per period.
        group.sample_size(10);
        group.measurement_time(Duration::from_secs(8));
    }
    for integrator in [Integrator::Rk4, Integrator::generalized_alpha()] {
        let (plant, tau) = started::<NE, D, N>(integrator);
        let id = BenchmarkId::new(
            format!("{}_{}steps", integrator.name(), plant.substeps()),
            NE,
        );
        group.bench_with_input(id, &NE, |b, _| {
            b.iter_batched_ref(
                || plant.clone(),
                |p| p.step(black_box(&tau)).unwrap(),
                BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

fn plant_period(c: &mut Criterion) {
    period_sized::<1, 11, 8>(c);
    period_sized::<2, 19, 16>(c);
    period_sized::<4, 35, 32>(c);
    period_sized::<8, 67, 64>(c);
}

criterion_group!(benches, plant_period);
criterion_main!(benches);
