//! The paper cases (3 s, the controller at the plant's mesh) with
//! generalized-α (the default, and one step per period) against RK4 with
//! `refine` times its automatic substeps: largest joint error and largest
//! per-axis tip error. The NE = 8 numbers of docs/control.md come from
//! `paper_vs_rk4 8 1` (RK4's 166 substeps: about 90 s per case here).
//!
//! ```text
//! cargo run -p flexloop-plant --release --example paper_vs_rk4 -- <NE> <refine>
//! ```
use flexloop_control::{Controller, PaperCase};
use flexloop_plant::{Integrator, Plant, PlantConfig};
fn run<const NE: usize, const D: usize, const N: usize>(
    case: PaperCase,
    integ: Integrator,
    sub: Option<usize>,
) -> Vec<([f64; 3], [f64; 3])> {
    let mut ctrl = Controller::<NE, D, N>::new(case.config()).unwrap();
    let mut plant = Plant::<NE, D, N>::with_integrator(
        PaperCase::arm(),
        PlantConfig {
            period: 1e-3,
            substeps: sub,
        },
        integ,
    )
    .unwrap();
    plant
        .rest_at(&ctrl.trajectory().at(0.0).unwrap().q)
        .unwrap();
    let mut out = vec![];
    for k in 0..3000 {
        let m = plant.measurement();
        let cmd = ctrl.step(k as f64 * 1e-3, &m);
        if let Err(e) = plant.step(&cmd.torque) {
            println!("{} failed at {k}: {e}", integ.name());
            break;
        }
        let m = plant.measurement();
        out.push((m.q[..3].try_into().unwrap(), m.tip));
    }
    out
}
fn study<const NE: usize, const D: usize, const N: usize>(refmul: usize) {
    for case in PaperCase::ALL {
        let auto = Plant::<NE, D, N>::new(PaperCase::arm(), PlantConfig::default())
            .unwrap()
            .substeps();
        let t0 = std::time::Instant::now();
        let r = run::<NE, D, N>(case, Integrator::Rk4, Some(auto * refmul));
        let tr = t0.elapsed().as_secs_f64();
        for integ in [
            Integrator::generalized_alpha(),
            Integrator::GeneralizedAlpha {
                rho_inf: 0.8,
                steps_per_period: 1,
                newton_iterations: 2,
            },
        ] {
            let t0 = std::time::Instant::now();
            let g = run::<NE, D, N>(case, integ, None);
            let tg = t0.elapsed().as_secs_f64();
            let (mut je, mut te) = (0.0f64, 0.0f64);
            for (a, b) in g.iter().zip(&r) {
                for i in 0..3 {
                    je = je.max((a.0[i] - b.0[i]).abs());
                    te = te.max((a.1[i] - b.1[i]).abs());
                }
            }
            println!(
                "NE={NE} case {:?} {integ:?}: joints {je:.2e} rad, tip {:.2e} mm (ref {} substeps {tr:.1}s, ga {tg:.2}s, {} periods)",
                case.number(),
                te * 1e3,
                auto * refmul,
                g.len()
            );
        }
    }
}
fn main() {
    let arg = |i: usize| {
        std::env::args()
            .nth(i)
            .and_then(|s| s.parse::<usize>().ok())
    };
    let (Some(ne), Some(m)) = (arg(1), arg(2)) else {
        eprintln!("usage: paper_vs_rk4 <2|4|8> <refine>");
        return;
    };
    match ne {
        2 => study::<2, 19, 16>(m),
        4 => study::<4, 35, 32>(m),
        8 => study::<8, 67, 64>(m),
        _ => {}
    }
}
