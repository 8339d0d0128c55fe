//! What the loop tests share.

use flexloop_control::PaperCase;
use flexloop_node::RunConfig;
use flexloop_node::safety::SafetyConfig;
use flexloop_plant::Integrator;

/// Paper case 3 at NE = 2 (RK4 plant), 1 kHz, for `cycles` periods.
pub fn case3(cycles: usize) -> RunConfig {
    RunConfig {
        plant_elements: 2,
        controller_elements: 2,
        period: 1e-3,
        cycles,
        plant: PaperCase::arm(),
        substeps: None,
        integrator: Integrator::Rk4,
        controller: PaperCase::MassLowStiffHighRobust.config(),
        continuous: false,
        safety: SafetyConfig::default(),
    }
}
