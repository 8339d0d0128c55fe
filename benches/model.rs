//! Cost of evaluating the arm's dynamics M(q), h(q, q') and c(q) together
//! (`FlexArm::dynamics_into`), and of a full forward-dynamics solve, for
//! NE = 1, 2, 4, 8 on a fixed, seeded state with deflections.
//!
//! Run: `cargo bench --bench model`. Figures go to docs/performance.md.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use flexloop_model::{ArmParams, Dynamics, FlexArm};
use nalgebra::{SVector, Vector3};
use std::hint::black_box;

/// A reproducible state: joints at the paper's helix start, small
/// deflections and rates from a fixed linear congruential sequence.
fn state<const D: usize>() -> (SVector<f64, D>, SVector<f64, D>) {
    let mut x: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut q = SVector::<f64, D>::zeros();
    let mut qd = SVector::<f64, D>::zeros();
    q[1] = 1.0029;
    q[2] = -2.1674;
    for i in 0..D {
        if i >= 3 {
            q[i] = 0.01 * next();
        }
        qd[i] = next();
    }
    (q, qd)
}

fn bench_size<const NE: usize, const D: usize, const N: usize>(c: &mut Criterion) {
    let arm = FlexArm::<NE, D, N>::new(ArmParams::table1()).unwrap();
    let (q, qd) = state::<D>();
    let mut out = Dynamics::<D>::zeros();
    c.benchmark_group("model/M_h_c").bench_with_input(
        BenchmarkId::from_parameter(NE),
        &NE,
        |b, _| b.iter(|| arm.dynamics_into(black_box(&q), black_box(&qd), &mut out)),
    );
    let tau = Vector3::new(1.0, 2.0, 3.0);
    c.benchmark_group("model/forward_dynamics")
        .bench_with_input(BenchmarkId::from_parameter(NE), &NE, |b, _| {
            b.iter(|| arm.accelerations(black_box(&q), black_box(&qd), black_box(&tau)))
        });
}

fn model(c: &mut Criterion) {
    bench_size::<1, 11, 8>(c);
    bench_size::<2, 19, 16>(c);
    bench_size::<4, 35, 32>(c);
    bench_size::<8, 67, 64>(c);
}

criterion_group!(benches, model);
criterion_main!(benches);
