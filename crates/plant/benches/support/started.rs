//! The started plant the bench and the callgrind example both step (one
//! file, included by both).

use flexloop_control::PaperCase;
use flexloop_plant::{Integrator, Plant, PlantConfig};
use nalgebra::{SVector, Vector3};

/// The plant one period into a move: started, so generalized-α's first
/// step (which also solves for the starting accelerations) is behind it.
pub fn started<const NE: usize, const D: usize, const N: usize>(
    integrator: Integrator,
) -> (Plant<NE, D, N>, [f64; 3]) {
    let mut plant =
        Plant::<NE, D, N>::with_integrator(PaperCase::arm(), PlantConfig::default(), integrator)
            .unwrap();
    plant.rest_at(&Vector3::new(0.0, 1.0029, -2.1674)).unwrap();
    let hold = plant.arm().gravity_vector(plant.q());
    let tau = [hold[0], hold[1], hold[2]];
    let mut qd = SVector::<f64, D>::zeros();
    qd[0] = 1.0;
    qd[1] = -0.5;
    qd[2] = 1.0;
    let q = *plant.q();
    plant.set_state(&q, &qd);
    plant.step(&tau).unwrap();
    (plant, tau)
}
