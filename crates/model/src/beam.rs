//! Euler-Bernoulli beam elements with cubic Hermite shape functions, and the
//! shape integrals of one clamped link that the arm dynamics need.
//!
//! Element local degrees of freedom, per bending plane: (d1, d1', d2, d2'),
//! the displacement and slope at the element's left and right nodes.
//! Node 0 of every link is clamped to its hub and carries no coordinate;
//! nodes 1..=NE carry (v, v', w, w') in that order.

use crate::real::Real;

/// 4-point Gauss-Legendre rule on [-1, 1]: exact to degree 7, enough for
/// every integrand here (products of two cubics, times x at most).
const GAUSS4: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_8),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_8),
];

/// Hermite shape functions of an element of length `l` at local
/// coordinate `s` in [0, l].
pub fn hermite(s: f64, l: f64) -> [f64; 4] {
    let xi = s / l;
    let xi2 = xi * xi;
    let xi3 = xi2 * xi;
    [
        1.0 - 3.0 * xi2 + 2.0 * xi3,
        l * (xi - 2.0 * xi2 + xi3),
        3.0 * xi2 - 2.0 * xi3,
        l * (xi3 - xi2),
    ]
}

/// Slopes d/ds of the Hermite shape functions.
pub fn hermite_slope(s: f64, l: f64) -> [f64; 4] {
    let xi = s / l;
    let xi2 = xi * xi;
    [
        6.0 * (xi2 - xi) / l,
        1.0 - 4.0 * xi + 3.0 * xi2,
        6.0 * (xi - xi2) / l,
        3.0 * xi2 - 2.0 * xi,
    ]
}

/// The standard element stiffness matrix EI/l^3 [...] of one bending plane.
pub fn element_stiffness(ei: f64, l: f64) -> [[f64; 4]; 4] {
    let k = ei / (l * l * l);
    let (l1, l2) = (l, l * l);
    [
        [12.0 * k, 6.0 * l1 * k, -12.0 * k, 6.0 * l1 * k],
        [6.0 * l1 * k, 4.0 * l2 * k, -6.0 * l1 * k, 2.0 * l2 * k],
        [-12.0 * k, -6.0 * l1 * k, 12.0 * k, -6.0 * l1 * k],
        [6.0 * l1 * k, 2.0 * l2 * k, -6.0 * l1 * k, 4.0 * l2 * k],
    ]
}

/// Link-local coordinate index of element `e`'s local dof `a` (0..4) in
/// bending plane `plane` (0 = v, 1 = w); `None` at the clamped root.
#[inline]
pub fn dof_index(e: usize, a: usize, plane: usize) -> Option<usize> {
    let node = e + a / 2;
    if node == 0 {
        None
    } else {
        Some(4 * (node - 1) + 2 * plane + (a % 2))
    }
}

/// Inertia and stiffness integrals of one clamped link with NE elements,
/// with an optional point mass at its tip folded in (the payload).
///
/// For the deflection field v(x) = sum N_k(x) q_k (likewise w), these are
/// the constant integrals from which every configuration-dependent term of
/// the kinetic energy is formed:
/// `mass = int dm`, `first_moment = int x dm`, `second_moment = int x^2 dm`,
/// `element_mass[e] = int N N^T dm` over element e, `node_n1[n] = int N_n dm`,
/// `node_nx[n] = int x N_n dm` (per node n = 1..NE and kind (d, d')).
///
/// `T` is the scalar ([`Real`]); the integrals are computed in f64 and
/// rounded once ([`Self::cast`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkInertia<const NE: usize, T: Real = f64> {
    /// Link length, m.
    pub length: T,
    /// Element length, m.
    pub element_length: T,
    /// Total mass including the tip mass, kg.
    pub mass: T,
    /// int x dm, kg m.
    pub first_moment: T,
    /// int x^2 dm, kg m^2.
    pub second_moment: T,
    /// Consistent element mass matrices (the last one holds the tip mass).
    pub element_mass: [[[T; 4]; 4]; NE],
    /// Element stiffness matrix (identical for all elements).
    pub element_stiffness: [[T; 4]; 4],
    /// int N dm for node 1..=NE, (displacement, slope) shape functions.
    pub node_n1: [[T; 2]; NE],
    /// int x N dm for node 1..=NE.
    pub node_nx: [[T; 2]; NE],
}

impl<const NE: usize> LinkInertia<NE> {
    /// Integrates the shape integrals of a uniform link by Gauss quadrature
    /// (exact for these polynomial integrands) and adds `tip_mass` at x = L.
    pub fn new(rho_a: f64, ei: f64, length: f64, tip_mass: f64) -> Self {
        let l = length / NE as f64;
        let mut link = Self {
            length,
            element_length: l,
            mass: 0.0,
            first_moment: 0.0,
            second_moment: 0.0,
            element_mass: [[[0.0; 4]; 4]; NE],
            element_stiffness: element_stiffness(ei, l),
            node_n1: [[0.0; 2]; NE],
            node_nx: [[0.0; 2]; NE],
        };
        for e in 0..NE {
            let x0 = e as f64 * l;
            for (xi, wg) in GAUSS4 {
                let s = 0.5 * l * (xi + 1.0);
                let dm = rho_a * 0.5 * l * wg;
                let x = x0 + s;
                let n = hermite(s, l);
                link.mass += dm;
                link.first_moment += dm * x;
                link.second_moment += dm * x * x;
                for a in 0..4 {
                    for b in 0..4 {
                        link.element_mass[e][a][b] += dm * n[a] * n[b];
                    }
                    let node = e + a / 2;
                    if node > 0 {
                        link.node_n1[node - 1][a % 2] += dm * n[a];
                        link.node_nx[node - 1][a % 2] += dm * x * n[a];
                    }
                }
            }
        }
        // The tip mass sits on the displacement dof of the last node, where
        // that node's displacement shape function is 1 and all others are 0.
        link.mass += tip_mass;
        link.first_moment += tip_mass * length;
        link.second_moment += tip_mass * length * length;
        link.element_mass[NE - 1][2][2] += tip_mass;
        link.node_n1[NE - 1][0] += tip_mass;
        link.node_nx[NE - 1][0] += tip_mass * length;
        link
    }

    /// The same integrals rounded to `T` (a copy for f64).
    pub fn cast<T: Real>(&self) -> LinkInertia<NE, T> {
        let m2 = |a: &[[f64; 2]; NE]| a.map(|r| r.map(T::of));
        let m4 = |a: &[[f64; 4]; 4]| a.map(|r| r.map(T::of));
        LinkInertia {
            length: T::of(self.length),
            element_length: T::of(self.element_length),
            mass: T::of(self.mass),
            first_moment: T::of(self.first_moment),
            second_moment: T::of(self.second_moment),
            element_mass: self.element_mass.map(|e| m4(&e)),
            element_stiffness: m4(&self.element_stiffness),
            node_n1: m2(&self.node_n1),
            node_nx: m2(&self.node_nx),
        }
    }

    /// The deflection (v, w) and its slope (v', w') at arc length `x`.
    pub fn deflection_at(&self, q: &[f64], off: usize, x: f64) -> ([f64; 2], [f64; 2]) {
        let l = self.element_length;
        // Clamp to the link so that x = L lands in the last element.
        let e = ((x / l) as usize).min(NE - 1);
        let s = x - e as f64 * l;
        let n = hermite(s, l);
        let dn = hermite_slope(s, l);
        let mut d = [0.0; 2];
        let mut slope = [0.0; 2];
        for plane in 0..2 {
            for a in 0..4 {
                if let Some(i) = dof_index(e, a, plane) {
                    d[plane] += n[a] * q[off + i];
                    slope[plane] += dn[a] * q[off + i];
                }
            }
        }
        (d, slope)
    }
}

impl<const NE: usize, T: Real> LinkInertia<NE, T> {
    /// Adds `M_e q` (element mass matrices, both planes) of this link to
    /// `out`. `q` and `out` hold the link's 4 NE coordinates from `off`.
    #[inline]
    pub fn add_mass_times(&self, q: &[T], off: usize, out: &mut [T]) {
        for (e, me) in self.element_mass.iter().enumerate() {
            apply_element(me, e, q, off, out);
        }
    }

    /// [`Self::add_mass_times`] of two vectors in one pass over the
    /// element matrices: `out_a += M_e a`, `out_b += M_e b`.
    #[inline]
    pub fn add_mass_times_pair(
        &self,
        a: &[T],
        b: &[T],
        off: usize,
        out_a: &mut [T],
        out_b: &mut [T],
    ) {
        for (e, me) in self.element_mass.iter().enumerate() {
            for plane in 0..2 {
                for (r, row) in me.iter().enumerate() {
                    let Some(i) = dof_index(e, r, plane) else {
                        continue;
                    };
                    let (mut acc_a, mut acc_b) = (T::zero(), T::zero());
                    for (c, &m) in row.iter().enumerate() {
                        if let Some(j) = dof_index(e, c, plane) {
                            acc_a += m * a[off + j];
                            acc_b += m * b[off + j];
                        }
                    }
                    out_a[off + i] += acc_a;
                    out_b[off + i] += acc_b;
                }
            }
        }
    }

    /// Adds `K q` of this link to `out` (layout as [`Self::add_mass_times`]).
    #[inline]
    pub fn add_stiffness_times(&self, q: &[T], off: usize, out: &mut [T]) {
        for e in 0..NE {
            apply_element(&self.element_stiffness, e, q, off, out);
        }
    }
}

#[inline]
fn apply_element<T: Real>(me: &[[T; 4]; 4], e: usize, q: &[T], off: usize, out: &mut [T]) {
    for plane in 0..2 {
        for (a, row) in me.iter().enumerate() {
            let Some(i) = dof_index(e, a, plane) else {
                continue;
            };
            let mut acc = T::zero();
            for (b, &m) in row.iter().enumerate() {
                if let Some(j) = dof_index(e, b, plane) {
                    acc += m * q[off + j];
                }
            }
            out[off + i] += acc;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook consistent mass matrix rho A l / 420 [...].
    fn textbook_mass(rho_a: f64, l: f64) -> [[f64; 4]; 4] {
        let c = rho_a * l / 420.0;
        [
            [156.0 * c, 22.0 * l * c, 54.0 * c, -13.0 * l * c],
            [
                22.0 * l * c,
                4.0 * l * l * c,
                13.0 * l * c,
                -3.0 * l * l * c,
            ],
            [54.0 * c, 13.0 * l * c, 156.0 * c, -22.0 * l * c],
            [
                -13.0 * l * c,
                -3.0 * l * l * c,
                -22.0 * l * c,
                4.0 * l * l * c,
            ],
        ]
    }

    #[test]
    fn quadrature_reproduces_the_textbook_element_integrals() {
        let link = LinkInertia::<2>::new(0.331, 1165.4916, 1.0, 0.0);
        let l = 0.5;
        let want = textbook_mass(0.331, l);
        for a in 0..4 {
            for b in 0..4 {
                assert!((link.element_mass[0][a][b] - want[a][b]).abs() < 1e-15);
            }
        }
        // int N dm of an element: rho A [l/2, l^2/12, l/2, -l^2/12]; node 1
        // collects the right end of element 0 and the left end of element 1.
        assert!((link.node_n1[0][0] - 0.331 * l).abs() < 1e-15);
        assert!(link.node_n1[0][1].abs() < 1e-15);
        assert!((link.node_n1[1][0] - 0.331 * l / 2.0).abs() < 1e-15);
        assert!((link.node_n1[1][1] + 0.331 * l * l / 12.0).abs() < 1e-15);
        // int x N dm at the tip node: x_e n1 + rho A int s N ds, with
        // int s N3 ds = 7 l^2/20 and int s N4 ds = -l^3/20.
        let tip_nx = l * 0.331 * l / 2.0 + 0.331 * 7.0 * l * l / 20.0;
        assert!((link.node_nx[1][0] - tip_nx).abs() < 1e-15);
        let tip_nx_slope = -l * 0.331 * l * l / 12.0 - 0.331 * l * l * l / 20.0;
        assert!((link.node_nx[1][1] - tip_nx_slope).abs() < 1e-15);
        assert!((link.mass - 0.331).abs() < 1e-15);
        assert!((link.first_moment - 0.331 / 2.0).abs() < 1e-15);
        assert!((link.second_moment - 0.331 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn shape_functions_interpolate_nodes_and_rigid_motions() {
        let l = 0.3;
        for s in [0.0, 0.05, 0.17, 0.3] {
            let n = hermite(s, l);
            // A rigid translation (1, 0, 1, 0) and a rigid rotation
            // (0, 1, l, 1) are reproduced exactly.
            assert!((n[0] + n[2] - 1.0).abs() < 1e-14);
            assert!((n[1] + n[2] * l + n[3] - s).abs() < 1e-14);
            let dn = hermite_slope(s, l);
            assert!((dn[1] + dn[2] * l + dn[3] - 1.0).abs() < 1e-14);
        }
        assert_eq!(hermite(0.0, l), [1.0, 0.0, 0.0, 0.0]);
    }
}
