//! One control step (paper case 3: scaled model and robust compensator,
//! NE = 2) and one plant period of 1 ms (NE = 1, 2, 4) on the paper's
//! start state.
//!
//! Run: `cargo bench --bench control`. Figures go to docs/performance.md.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use flexloop_control::{Controller, ControllerConfig, RobustConfig};
use flexloop_model::ArmParams;
use flexloop_plant::{Plant, PlantConfig};
use std::hint::black_box;

fn control_step(c: &mut Criterion) {
    let cfg = ControllerConfig::paper(
        ArmParams::table1().scaled(0.75, 1.25),
        Some(RobustConfig::paper()),
    );
    let mut ctrl = Controller::<2, 19, 16>::new(cfg).unwrap();
    let mut plant = Plant::<2, 19, 16>::new(ArmParams::table1(), PlantConfig::default()).unwrap();
    plant
        .rest_at(&ctrl.trajectory().at(0.0).unwrap().q)
        .unwrap();
    let mut m = plant.measurement();
    m.qd[0] = 1.0; // moving, so every term is exercised
    c.bench_function("control/step_case3_ne2", |b| {
        b.iter(|| ctrl.step(black_box(0.3), black_box(&m)))
    });
}

fn plant_period_sized<const NE: usize, const D: usize, const N: usize>(c: &mut Criterion) {
    let mut plant = Plant::<NE, D, N>::new(ArmParams::table1(), PlantConfig::default()).unwrap();
    plant
        .rest_at(&nalgebra::Vector3::new(0.0, 1.0029, -2.1674))
        .unwrap();
    let hold = plant.arm().gravity_vector(plant.q());
    let tau = [hold[0], hold[1], hold[2]];
    let (q0, qd0) = (*plant.q(), *plant.qd());
    let id = BenchmarkId::new(
        format!("plant/period_1ms_substeps_{}", plant.substeps()),
        NE,
    );
    c.bench_with_input(id, &NE, |b, _| {
        b.iter(|| {
            plant.set_state(&q0, &qd0);
            plant.step(black_box(&tau)).unwrap()
        })
    });
}

fn plant_period(c: &mut Criterion) {
    plant_period_sized::<1, 11, 8>(c);
    plant_period_sized::<2, 19, 16>(c);
    plant_period_sized::<4, 35, 32>(c);
}

criterion_group!(benches, control_step, plant_period);
criterion_main!(benches);
