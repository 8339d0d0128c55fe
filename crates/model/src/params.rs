//! Physical parameters of the arm (paper Table 1) and their validation.

use core::fmt;

/// How hub 3's inertia moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Hub3 {
    /// The design notes' convention of record: hub 3 turns with link 3's
    /// body frame, so also with link 2's tip slope; its kinetic energy is
    /// (1/2) I_h3 (omega_3 . z_3)^2 and joint 3's reaction loads link 2's
    /// tip. Joints held, link 2's first mode is ~2.9 Hz.
    #[default]
    Coupled,
    /// The common actuator-rotor simplification: kinetic energy
    /// (1/2) I_h3 q3'^2, the hub spinning with the joint rate alone, with no
    /// inertial coupling to the links. The paper's Table 2 magnitudes
    /// point to this form (docs/model.md, "Hub 3").
    JointRate,
}

/// Physical parameters of the 3R elbow arm, in SI units.
///
/// Index 0 of the two-element arrays is link 2 (the upper arm), index 1 is
/// link 3 (the forearm): links 2 and 3 are the flexible ones.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ArmParams {
    /// Mass of the rigid vertical link 1, kg. It lies on the z0 axis, so it
    /// only adds a constant to the potential energy.
    pub link1_mass: f64,
    /// Mass per unit length of links 2 and 3, kg/m.
    pub rho_a: [f64; 2],
    /// Point mass at the deformed tip of link 3, kg.
    pub payload_mass: f64,
    /// Link lengths a1, a2, a3, m.
    pub lengths: [f64; 3],
    /// Hub inertias I_h1, I_h2, I_h3 about their joint axes, kg m^2.
    pub hub_inertia: [f64; 3],
    /// Flexural rigidity EI of links 2 and 3 (both bending planes), N m^2.
    pub ei: [f64; 2],
    /// Gravitational acceleration along -z0, m/s^2 (0 allowed).
    pub gravity: f64,
    /// Stiffness-proportional damping coefficient beta (damping force
    /// beta K q_f'), s. 0 (the paper's choice) means no material damping.
    pub damping_beta: f64,
    /// How hub 3's inertia moves.
    pub hub3: Hub3,
}

impl Default for ArmParams {
    fn default() -> Self {
        Self::table1()
    }
}

impl ArmParams {
    /// The paper's Table 1, with g = 9.81 m/s^2 and no material damping.
    pub const fn table1() -> Self {
        Self {
            link1_mass: 3.66,
            rho_a: [0.331, 0.331],
            payload_mass: 0.1,
            lengths: [0.12, 1.0, 1.0],
            hub_inertia: [0.4, 3.275, 3.275],
            ei: [1165.4916, 1165.4916],
            gravity: 9.81,
            damping_beta: 0.0,
            hub3: Hub3::Coupled,
        }
    }

    /// The same arm with every mass and inertia (rho A, payload, m1, hubs)
    /// scaled by `mass` and both EI by `stiffness`: the paper's model
    /// uncertainty (case 2: 0.75, 1.0; case 3: 0.75, 1.25).
    pub fn scaled(&self, mass: f64, stiffness: f64) -> Self {
        let mut p = *self;
        p.link1_mass *= mass;
        p.payload_mass *= mass;
        for r in &mut p.rho_a {
            *r *= mass;
        }
        for i in &mut p.hub_inertia {
            *i *= mass;
        }
        for e in &mut p.ei {
            *e *= stiffness;
        }
        p
    }

    /// Checks every field: finite; lengths, rho A and EI strictly
    /// positive; masses, hub inertias, gravity and damping non-negative.
    ///
    /// A zero hub inertia keeps M positive definite, the links' rho A
    /// being positive, except for `hub_inertia[0] = 0` where every mass
    /// point lies on the z0 axis (joint 1 then has no inertia), a
    /// configuration where the rigid Jacobian is singular too.
    pub fn validate(&self) -> Result<(), ParamError> {
        let positive: [(&'static str, f64); 7] = [
            ("rho_a[0]", self.rho_a[0]),
            ("rho_a[1]", self.rho_a[1]),
            ("lengths[0]", self.lengths[0]),
            ("lengths[1]", self.lengths[1]),
            ("lengths[2]", self.lengths[2]),
            ("ei[0]", self.ei[0]),
            ("ei[1]", self.ei[1]),
        ];
        let non_negative: [(&'static str, f64); 7] = [
            ("hub_inertia[0]", self.hub_inertia[0]),
            ("hub_inertia[1]", self.hub_inertia[1]),
            ("hub_inertia[2]", self.hub_inertia[2]),
            ("link1_mass", self.link1_mass),
            ("payload_mass", self.payload_mass),
            ("gravity", self.gravity),
            ("damping_beta", self.damping_beta),
        ];
        for (name, v) in positive.iter().chain(non_negative.iter()) {
            if !v.is_finite() {
                return Err(ParamError::NotFinite(name));
            }
        }
        for (name, v) in positive {
            if v <= 0.0 {
                return Err(ParamError::NotPositive(name));
            }
        }
        for (name, v) in non_negative {
            if v < 0.0 {
                return Err(ParamError::Negative(name));
            }
        }
        Ok(())
    }
}

/// Why a parameter set was refused; each variant names the field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamError {
    /// The field is NaN or infinite.
    NotFinite(&'static str),
    /// The field must be strictly positive.
    NotPositive(&'static str),
    /// The field must not be negative.
    Negative(&'static str),
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFinite(n) => write!(f, "arm parameter `{n}` must be finite"),
            Self::NotPositive(n) => write!(f, "arm parameter `{n}` must be positive"),
            Self::Negative(n) => write!(f, "arm parameter `{n}` must not be negative"),
        }
    }
}

impl core::error::Error for ParamError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table1_is_valid_and_scaling_touches_masses_and_stiffness_only() {
        let p = ArmParams::table1();
        assert_eq!(p.validate(), Ok(()));
        let s = p.scaled(0.75, 1.25);
        assert_eq!(s.rho_a[0], 0.331 * 0.75);
        assert_eq!(s.hub_inertia[2], 3.275 * 0.75);
        assert_eq!(s.payload_mass, 0.1 * 0.75);
        assert_eq!(s.ei[1], 1165.4916 * 1.25);
        assert_eq!(s.lengths, p.lengths);
        assert_eq!(s.gravity, p.gravity);
    }

    #[test]
    fn bad_fields_are_named() {
        let mut p = ArmParams::table1();
        p.ei[1] = f64::NAN;
        assert_eq!(p.validate(), Err(ParamError::NotFinite("ei[1]")));
        let mut p = ArmParams::table1();
        p.lengths[2] = 0.0;
        assert_eq!(p.validate(), Err(ParamError::NotPositive("lengths[2]")));
        let mut p = ArmParams::table1();
        p.payload_mass = -0.1;
        assert_eq!(p.validate(), Err(ParamError::Negative("payload_mass")));
        let mut p = ArmParams::table1();
        p.payload_mass = 0.0;
        assert_eq!(p.validate(), Ok(()));
        p.hub_inertia = [0.0; 3];
        assert_eq!(p.validate(), Ok(()));
        p.hub_inertia[2] = -1e-9;
        assert_eq!(p.validate(), Err(ParamError::Negative("hub_inertia[2]")));
    }
}
