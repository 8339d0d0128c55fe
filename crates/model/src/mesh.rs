//! A coarse mesh's coordinates inside a finer mesh's.
//!
//! With NE_f = r NE_c elements per link (r a whole number), node j of the
//! coarse mesh (1..=NE_c) sits where node r j of the fine one does. Hermite
//! nodal coordinates are the deflection and the slope in each plane
//! (v, v', w, w'), so the coarse coordinates are a subset of the fine
//! ones: the joint angles, and at each coarse node the four values of the
//! fine node at the same place ([`MeshMap`]). Sampling a fine deflection
//! field at the coarse nodes is what a drive with sensors at the
//! controller model's nodes would read; for a field the coarse mesh can
//! represent exactly (a cubic per coarse element) it gives exactly the
//! coarse coordinates of that field.
//!
//! Coordinate order (docs/model.md): `[q1, q2, q3, link 2 node 1 (v, v',
//! w, w'), …, link 2 node NE, link 3 node 1, …, link 3 node NE]`.

use core::fmt;

/// Why two meshes cannot be mapped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshError {
    /// The coarse element count is 0 or does not divide the fine one.
    NotDividing {
        /// Elements per link of the fine mesh.
        fine: usize,
        /// Elements per link of the coarse mesh.
        coarse: usize,
    },
    /// An element count with no compiled instance (1, 2, 4 and 8 have one).
    Elements(usize),
    /// The coarse mesh's coordinate count is not 3 + 8 NE_c.
    Size {
        /// Coordinates expected.
        expected: usize,
        /// Coordinates given.
        got: usize,
    },
}

impl fmt::Display for MeshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NotDividing { fine, coarse } => write!(
                f,
                "a model mesh of {coarse} elements per link is not a coarsening of a plant mesh of {fine} (the plant's count must be a whole multiple of the controller's)"
            ),
            Self::Elements(n) => {
                write!(f, "unsupported element count {n} (use 1, 2, 4 or 8)")
            }
            Self::Size { expected, got } => {
                write!(f, "{got} coordinates given where {expected} were expected")
            }
        }
    }
}

impl core::error::Error for MeshError {}

/// Calls `$f::<NE, D, N>($args)` for a run-time count `$ne` of elements
/// per link (1, 2, 4 or 8), with `D = 3 + 8 NE` coordinates of which
/// `N = 8 NE` are flexible: the one place where a count becomes the sizes
/// of a statically sized arm. Another count is
/// `Err(MeshError::Elements(ne).into())`, so `$f` returns a `Result` whose
/// error converts from [`MeshError`] (`anyhow::Error` does).
///
/// NE fixes D and N, yet the arm carries all three as const parameters:
/// stable Rust cannot compute an array length from a generic parameter
/// (`[f64; 3 + 8 * NE]` is "generic parameters may not be used in const
/// operations"), and nalgebra's type-level dimensions would put an
/// allocator bound on every signature. `FlexArm` asserts at compile time
/// that the three agree.
///
/// ```
/// use flexloop_model::{FlexArm, ArmParams, MeshError, with_mesh};
///
/// fn coords<const NE: usize, const D: usize, const N: usize>() -> Result<usize, MeshError> {
///     let arm = FlexArm::<NE, D, N>::new(ArmParams::table1()).expect("Table 1 is valid");
///     Ok(arm.mass_matrix(&nalgebra::SVector::zeros()).nrows())
/// }
/// assert_eq!(with_mesh!(4, coords()), Ok(35));
/// assert_eq!(with_mesh!(3, coords()), Err(MeshError::Elements(3)));
/// ```
#[macro_export]
macro_rules! with_mesh {
    ($ne:expr, $f:ident ( $($arg:expr),* $(,)? )) => {
        match $ne {
            1 => $f::<1, 11, 8>($($arg),*),
            2 => $f::<2, 19, 16>($($arg),*),
            4 => $f::<4, 35, 32>($($arg),*),
            8 => $f::<8, 67, 64>($($arg),*),
            other => Err($crate::MeshError::Elements(other).into()),
        }
    };
}

/// Number of generalized coordinates of a mesh of `ne` elements per link.
pub const fn coords_of(ne: usize) -> usize {
    3 + 8 * ne
}

/// Index, among the fine mesh's coordinates, of coordinate `i` of the
/// coarse mesh (`None` if the meshes do not divide or `i` is out of
/// range).
pub const fn fine_index(fine: usize, coarse: usize, i: usize) -> Option<usize> {
    if coarse == 0 || !fine.is_multiple_of(coarse) || i >= coords_of(coarse) {
        return None;
    }
    if i < 3 {
        return Some(i);
    }
    let r = fine / coarse;
    let f = i - 3;
    let link = f / (4 * coarse);
    let node = (f % (4 * coarse)) / 4 + 1;
    let dof = f % 4;
    Some(3 + link * 4 * fine + 4 * (node * r - 1) + dof)
}

/// The coarse mesh's `DC` coordinates, gathered from a fine mesh's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MeshMap<const DC: usize> {
    index: [usize; DC],
    fine_coords: usize,
}

impl<const DC: usize> MeshMap<DC> {
    /// The map from a mesh of `fine` elements per link to one of `coarse`
    /// (`DC` must be 3 + 8 `coarse`); `fine == coarse` is the identity.
    pub fn new(fine: usize, coarse: usize) -> Result<Self, MeshError> {
        if DC != coords_of(coarse) {
            return Err(MeshError::Size {
                expected: coords_of(coarse),
                got: DC,
            });
        }
        let mut index = [0; DC];
        for (i, slot) in index.iter_mut().enumerate() {
            *slot = fine_index(fine, coarse, i).ok_or(MeshError::NotDividing { fine, coarse })?;
        }
        Ok(Self {
            index,
            fine_coords: coords_of(fine),
        })
    }

    /// The fine mesh's coordinate count (what `gather` reads).
    pub fn fine_coords(&self) -> usize {
        self.fine_coords
    }

    /// For each coarse coordinate, its index among the fine ones.
    pub fn index(&self) -> &[usize; DC] {
        &self.index
    }

    /// Copies the coarse mesh's coordinates out of the fine mesh's
    /// `fine` (at least [`Self::fine_coords`] values; refused otherwise,
    /// `out` unchanged).
    pub fn gather(&self, fine: &[f64], out: &mut [f64; DC]) -> Result<(), MeshError> {
        if fine.len() < self.fine_coords {
            return Err(MeshError::Size {
                expected: self.fine_coords,
                got: fine.len(),
            });
        }
        for (o, &i) in out.iter_mut().zip(self.index.iter()) {
            // In range: every index is below fine_coords (built so).
            *o = fine.get(i).copied().unwrap_or(f64::NAN);
        }
        Ok(())
    }

    /// What a drive with the coarse model's sensors reads of a fine
    /// mesh's state: joint angles and rates, the deflections and slopes at
    /// the coarse nodes with their rates, and the end point's position and
    /// velocity unchanged.
    pub fn measurement(
        &self,
        q: &[f64],
        qd: &[f64],
        tip: [f64; 3],
        tip_vel: [f64; 3],
        out: &mut crate::Measurement<DC>,
    ) -> Result<(), MeshError> {
        self.gather(q, &mut out.q)?;
        self.gather(qd, &mut out.qd)?;
        out.tip = tip;
        out.tip_vel = tip_vel;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::beam::{hermite, hermite_slope};
    use crate::{ArmParams, FlexArm};
    use nalgebra::SVector;

    #[test]
    fn indices_follow_the_node_order() {
        // NE 8 -> 2: coarse node 1 is fine node 4, coarse node 2 fine node 8.
        assert_eq!(fine_index(8, 2, 0), Some(0));
        assert_eq!(fine_index(8, 2, 2), Some(2));
        assert_eq!(fine_index(8, 2, 3), Some(3 + 4 * 3));
        assert_eq!(fine_index(8, 2, 6), Some(3 + 4 * 3 + 3));
        assert_eq!(fine_index(8, 2, 7), Some(3 + 4 * 7));
        // Link 3 starts after link 2's 4 NE coordinates in both meshes.
        assert_eq!(fine_index(8, 2, 11), Some(3 + 32 + 4 * 3));
        assert_eq!(fine_index(8, 2, 18), Some(66));
        assert_eq!(fine_index(8, 2, 19), None);
        assert_eq!(fine_index(2, 8, 3), None);
        assert_eq!(fine_index(8, 3, 3), None);
        assert_eq!(fine_index(4, 0, 0), None);
        let id = MeshMap::<19>::new(2, 2).unwrap();
        assert!(id.index().iter().enumerate().all(|(i, &j)| i == j));
        assert_eq!(
            MeshMap::<19>::new(2, 8),
            Err(MeshError::Size {
                expected: 67,
                got: 19
            })
        );
        assert_eq!(
            MeshMap::<67>::new(2, 8),
            Err(MeshError::NotDividing { fine: 2, coarse: 8 })
        );
        assert!(MeshMap::<35>::new(8, 4).is_ok() && MeshMap::<11>::new(4, 1).is_ok());
        let m = MeshMap::<19>::new(8, 2).unwrap();
        let mut out = [0.0; 19];
        assert!(m.gather(&[0.0; 66], &mut out).is_err());
    }

    /// The fine coordinates of the field the coarse coordinates `qc`
    /// describe: each coarse element's Hermite cubic evaluated (value and
    /// slope) at the fine nodes inside it.
    fn refine<const DC: usize, const DF: usize>(
        qc: &SVector<f64, DC>,
        lengths: [f64; 2],
    ) -> SVector<f64, DF> {
        let (nc, nf) = ((DC - 3) / 8, (DF - 3) / 8);
        let mut qf = SVector::<f64, DF>::zeros();
        for i in 0..3 {
            qf[i] = qc[i];
        }
        for link in 0..2 {
            let lc = lengths[link] / nc as f64;
            let node = |n: usize, k: usize| {
                if n == 0 {
                    0.0
                } else {
                    qc[3 + link * 4 * nc + 4 * (n - 1) + k]
                }
            };
            for j in 1..=nf {
                let x = lengths[link] * j as f64 / nf as f64;
                let e = (((x / lc) - 1e-9).floor() as usize).min(nc - 1);
                let s = x - e as f64 * lc;
                let (nv, ns) = (hermite(s, lc), hermite_slope(s, lc));
                for plane in 0..2 {
                    let d = [
                        node(e, 2 * plane),
                        node(e, 2 * plane + 1),
                        node(e + 1, 2 * plane),
                        node(e + 1, 2 * plane + 1),
                    ];
                    let at = 3 + link * 4 * nf + 4 * (j - 1) + 2 * plane;
                    qf[at] = (0..4).map(|a| nv[a] * d[a]).sum();
                    qf[at + 1] = (0..4).map(|a| ns[a] * d[a]).sum();
                }
            }
        }
        qf
    }

    #[test]
    fn a_field_the_coarse_mesh_represents_maps_to_its_coarse_coordinates() {
        let p = ArmParams::table1();
        let lengths = [p.lengths[1], p.lengths[2]];
        let coarse = FlexArm::<2, 19, 16>::new(p).unwrap();
        let fine = FlexArm::<8, 67, 64>::new(p).unwrap();
        let mid = FlexArm::<4, 35, 32>::new(p).unwrap();
        // A deflection of a few cm, different at every coordinate.
        let mut qc = SVector::<f64, 19>::zeros();
        qc[0] = 0.3;
        qc[1] = 0.6;
        qc[2] = -1.1;
        for i in 3..19 {
            qc[i] = 0.01 * ((i as f64) * 1.7).sin();
        }
        let qf: SVector<f64, 67> = refine(&qc, lengths);
        let map = MeshMap::<19>::new(8, 2).unwrap();
        let mut back = [0.0; 19];
        map.gather(qf.as_slice(), &mut back).unwrap();
        for i in 0..19 {
            assert!(
                (back[i] - qc[i]).abs() < 1e-15,
                "{i}: {} vs {}",
                back[i],
                qc[i]
            );
        }
        let tc = coarse.tip_position(&SVector::from(back));
        let tf = fine.tip_position(&qf);
        assert!((tc - tf).norm() < 1e-14, "{tc} vs {tf}");
        // Through NE = 4 as well: 8 -> 4 -> 2 is 8 -> 2.
        let m84 = MeshMap::<35>::new(8, 4).unwrap();
        let m42 = MeshMap::<19>::new(4, 2).unwrap();
        let mut q4 = [0.0; 35];
        m84.gather(qf.as_slice(), &mut q4).unwrap();
        let t4 = mid.tip_position(&SVector::from(q4));
        assert!((t4 - tf).norm() < 1e-14);
        let mut q2 = [0.0; 19];
        m42.gather(&q4, &mut q2).unwrap();
        assert_eq!(q2, back);
    }

    #[test]
    fn the_measurement_keeps_the_end_point_and_maps_the_rates() {
        let map = MeshMap::<11>::new(4, 1).unwrap();
        let q: [f64; 35] = core::array::from_fn(|i| i as f64);
        let qd: [f64; 35] = core::array::from_fn(|i| -(i as f64));
        let mut m = crate::Measurement::<11>::zeros();
        map.measurement(&q, &qd, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], &mut m)
            .unwrap();
        // NE 1's node 1 is NE 4's node 4 (the tip) on each link.
        assert_eq!(&m.q[..3], &[0.0, 1.0, 2.0]);
        assert_eq!(&m.q[3..7], &[15.0, 16.0, 17.0, 18.0]);
        assert_eq!(&m.q[7..], &[31.0, 32.0, 33.0, 34.0]);
        assert_eq!(m.qd[7], -31.0);
        assert_eq!((m.tip, m.tip_vel), ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]));
    }
}
