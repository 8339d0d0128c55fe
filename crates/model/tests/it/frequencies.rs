//! Natural frequencies: one cantilever against the exact Euler-Bernoulli
//! values and the FE reference table of the design notes, and the arm's FE
//! frequencies falling as the mesh is refined (the over-estimation that the
//! paper's section 3.1 rests on).

use flexloop_model::{ArmParams, FlexArm, cantilever_frequencies};
use nalgebra::{SVector, Vector3};

const RHO_A: f64 = 0.331;
const EI: f64 = 1165.4916;

/// Exact omega_k of a clamped-free beam of length 1 with a tip mass: the
/// k-th root of 1 + cos b cosh b + mu b (cos b sinh b - sin b cosh b) = 0,
/// mu = tip mass / beam mass, found by bisection.
fn exact_cantilever(k: usize, tip_mass: f64) -> f64 {
    let mu = tip_mass / RHO_A;
    let f = |b: f64| 1.0 + b.cos() * b.cosh() + mu * b * (b.cos() * b.sinh() - b.sin() * b.cosh());
    // The k-th root lies in ((k - 1) pi, k pi) for these mu.
    let (mut lo, mut hi) = (
        (k as f64 - 1.0) * core::f64::consts::PI + 1e-9,
        k as f64 * core::f64::consts::PI,
    );
    assert!(f(lo) * f(hi) < 0.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(lo) * f(mid) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let b = 0.5 * (lo + hi);
    b * b * (EI / RHO_A).sqrt()
}

fn close(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs()
}

#[test]
fn exact_cantilever_values_match_the_reference_table() {
    for (got, want) in [
        (exact_cantilever(1, 0.0), 208.637),
        (exact_cantilever(2, 0.0), 1307.51),
        (exact_cantilever(1, 0.1), 139.752),
        (exact_cantilever(2, 0.1), 1042.31),
    ] {
        assert!(close(got, want, 5e-6), "{got} vs {want}");
    }
}

fn fe_row<const NE: usize, const NS: usize>() -> [f64; 5] {
    let bare = cantilever_frequencies::<NE, NS>(RHO_A, EI, 1.0, 0.0).unwrap();
    let tip = cantilever_frequencies::<NE, NS>(RHO_A, EI, 1.0, 0.1).unwrap();
    [bare[0], bare[1], tip[0], tip[1], bare[NS - 1]]
}

#[test]
fn fe_cantilever_matches_the_reference_table_and_converges_from_above() {
    // NE, omega1, omega2, omega1 (tip), omega2 (tip), highest omega.
    let table: [(usize, [f64; 5]); 4] = [
        (1, [209.629, 2065.41, 139.880, 1439.22, 2065.0]),
        (2, [208.738, 1318.60, 139.765, 1050.62, 12944.0]),
        (4, [208.644, 1309.03, 139.753, 1043.00, 56553.0]),
        (8, [208.637, 1307.61, 139.752, 1042.35, 227391.0]),
    ];
    let rows = [
        fe_row::<1, 2>(),
        fe_row::<2, 4>(),
        fe_row::<4, 8>(),
        fe_row::<8, 16>(),
    ];
    let exact = [
        exact_cantilever(1, 0.0),
        exact_cantilever(2, 0.0),
        exact_cantilever(1, 0.1),
        exact_cantilever(2, 0.1),
    ];
    for ((ne, want), got) in table.iter().zip(rows.iter()) {
        for i in 0..4 {
            // The table is rounded to six figures: half a unit in the
            // sixth figure is at most 5e-6 relative.
            assert!(
                close(got[i], want[i], 5e-6),
                "NE {ne} col {i}: {} vs {}",
                got[i],
                want[i]
            );
            assert!(got[i] > exact[i], "FE must over-estimate: NE {ne} col {i}");
        }
        assert!(
            (got[4] - want[4]).abs() < 0.5 + 1e-5 * want[4],
            "NE {ne}: highest {}",
            got[4]
        );
    }
    // Once a mode is resolved the error falls by about 2^4 per halving of
    // the element length (h^4 convergence of cubic elements in frequency).
    for i in 0..4 {
        let ratio = (rows[2][i] - exact[i]) / (rows[3][i] - exact[i]);
        assert!(
            (12.0..20.0).contains(&ratio),
            "col {i} NE 4 -> 8: error ratio {ratio}"
        );
    }
}

fn arm_frequencies<const NE: usize, const D: usize, const N: usize>(qr: &Vector3<f64>) -> [f64; 8] {
    let arm = FlexArm::<NE, D, N>::new(ArmParams::table1()).unwrap();
    let mut q = SVector::<f64, D>::zeros();
    q.fixed_rows_mut::<3>(0).copy_from(qr);
    let w = arm.natural_frequencies(&q).unwrap();
    core::array::from_fn(|i| w[i])
}

#[test]
fn arm_frequencies_fall_as_the_mesh_is_refined() {
    for qr in [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.3, 0.5, -1.0),
        Vector3::new(0.0, 1.0029, -2.1674),
        Vector3::new(-1.2, -0.4, 2.5),
    ] {
        let rows = [
            arm_frequencies::<1, 11, 8>(&qr),
            arm_frequencies::<2, 19, 16>(&qr),
            arm_frequencies::<4, 35, 32>(&qr),
            arm_frequencies::<8, 67, 64>(&qr),
        ];
        for n in 0..3 {
            for i in 0..8 {
                // Nested meshes: by the min-max principle each frequency can
                // only fall when the mesh is refined.
                assert!(
                    rows[n + 1][i] <= rows[n][i] * (1.0 + 1e-11),
                    "q {qr:?} mode {i}: NE step {n} rose {} -> {}",
                    rows[n][i],
                    rows[n + 1][i]
                );
            }
        }
        // The higher modes, poorly resolved by one element, fall markedly.
        assert!(rows[3][5] < rows[0][5] * 0.9, "{rows:?}");
    }
}

#[test]
fn straight_arm_first_mode_is_near_the_rigid_forearm_ballpark() {
    // Link 2 as a cantilever carrying a rigid link 3 (tip mass 0.431 kg,
    // tip inertia 3.485 kg m^2) has omega1 = 17.97 rad/s. The flexible
    // forearm can only lower it, and only a little: link 3 is ~10x stiffer
    // in that mode.
    let w = arm_frequencies::<8, 67, 64>(&Vector3::zeros());
    assert!(w[0] < 17.97 && w[0] > 17.0, "omega1 = {}", w[0]);
}
