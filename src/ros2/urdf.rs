//! The arm as a URDF (`flexloop urdf`, and the export's
//! `/robot_description`), written by the `urdf-rs` crate.
//!
//! The tree, with the model's own frames (docs/model.md):
//! - `base_link` (the base, z up) → `joint1` (revolute about z) →
//!   `link1`, the rigid vertical link;
//! - → `joint2` (revolute, at the top of link 1, turned by Rx(π/2) as the
//!   model's R2 = Rz(q1) Rx(π/2) Rz(q2)) → `link2_seg0`;
//! - each flexible link is a chain of [`SEGMENTS`] segments
//!   (`link2_seg0` … `link2_seg11`, then `link2_tip`), joined by
//!   **floating** joints whose poses only the bag's `/tf` gives: the
//!   deflection. robot_state_publisher publishes nothing for a floating
//!   joint, so it is neither needed nor in the way; at zero deflection each
//!   floating joint is its origin, a segment further along the link;
//! - `link2_tip` → `joint3` (revolute about z) → `link3_seg0` … → `tip`,
//!   which carries the payload.
//!
//! With the flexible coordinates at zero and the floating joints at their
//! origins, the chain's forward kinematics are the model's rigid ones
//! (tested to 1e-12 m against `flexloop model`'s tip).
//!
//! ```
//! let s = flexloop::scenario::Scenario::preset("paper-case1")?;
//! let xml = flexloop::ros2::urdf::urdf(&s)?;
//! assert!(xml.contains("<joint name=\"joint2\" type=\"revolute\">"));
//! # Ok::<(), anyhow::Error>(())
//! ```

use crate::scenario::Scenario;
use anyhow::{Context, Result};
use flexloop_model::ArmParams;
use std::f64::consts::FRAC_PI_2;
use urdf_rs::{
    Axis, Color, Geometry, Inertia, Inertial, Joint, JointLimit, JointType, Link, LinkName, Mass,
    Material, Pose, Robot, Vec3, Vec4, Visual,
};

/// Segments each flexible link is drawn with (as the recorder's 3D scene).
pub const SEGMENTS: usize = crate::scene::LINK_SEGMENTS;

/// The links' drawn radius, m: Table 1 gives no cross-section (only ρA
/// and EI), so this is for the picture alone.
pub const VISUAL_RADIUS: f64 = 0.02;

/// The payload's drawn radius, m.
pub const PAYLOAD_RADIUS: f64 = 0.04;

/// The joints' velocity limit in the URDF, rad/s: the model has none and
/// URDF requires one; a bound no run of the paper's comes near.
pub const VELOCITY_LIMIT: f64 = 100.0;

/// The names of the three revolute joints, in the order of q.
pub const JOINTS: [&str; 3] = ["joint1", "joint2", "joint3"];

/// The root link.
pub const BASE: &str = "base_link";

/// The name of segment `k` of flexible link `link` (2 or 3); `k` =
/// [`SEGMENTS`] is the link's end (`link2_tip`, or `tip` for link 3).
pub fn segment(link: usize, k: usize) -> String {
    match (link, k) {
        (3, k) if k == SEGMENTS => "tip".into(),
        (l, k) if k == SEGMENTS => format!("link{l}_tip"),
        (l, k) => format!("link{l}_seg{k}"),
    }
}

/// The floating joint that places segment `k` (1 to [`SEGMENTS`]) of
/// `link`.
pub fn flex_joint(link: usize, k: usize) -> String {
    format!("link{link}_flex{k}")
}

fn pose(xyz: [f64; 3], rpy: [f64; 3]) -> Pose {
    Pose {
        xyz: Vec3(xyz),
        rpy: Vec3(rpy),
    }
}

fn material(name: &str, rgba: [f64; 4]) -> Option<Material> {
    Some(Material {
        name: name.into(),
        color: Some(Color { rgba: Vec4(rgba) }),
        texture: None,
    })
}

/// A slender rod's inertial of `mass` and `length` along `axis` (0: x,
/// 2: z) from the link's origin, plus `hub` about z (a hub's inertia
/// about its joint axis, the only one the model has: a massless
/// rotor's inertia is the same about every point).
fn rod(mass: f64, length: f64, axis: usize, hub: f64) -> Inertial {
    let across = mass * length * length / 12.0;
    let mut centre = [0.0; 3];
    centre[axis] = length / 2.0;
    let (ixx, izz) = if axis == 0 {
        (0.0, across)
    } else {
        (across, 0.0)
    };
    Inertial {
        origin: pose(centre, [0.0; 3]),
        mass: Mass { value: mass },
        inertia: Inertia {
            ixx,
            iyy: across,
            izz: izz + hub,
            ..Inertia::default()
        },
    }
}

fn cylinder(length: f64, axis: usize, colour: &str, rgba: [f64; 4]) -> Visual {
    let mut centre = [0.0; 3];
    centre[axis] = length / 2.0;
    // A URDF cylinder lies along its z axis: turned onto x for the
    // flexible links.
    let rpy = if axis == 0 {
        [0.0, FRAC_PI_2, 0.0]
    } else {
        [0.0; 3]
    };
    Visual {
        name: None,
        origin: pose(centre, rpy),
        geometry: Geometry::Cylinder {
            radius: VISUAL_RADIUS,
            length,
        },
        material: material(colour, rgba),
    }
}

fn link(name: &str, inertial: Inertial, visual: Vec<Visual>) -> Link {
    Link {
        name: name.into(),
        inertial,
        visual,
        collision: Vec::new(),
    }
}

fn joint(
    name: &str,
    kind: JointType,
    parent: &str,
    child: &str,
    origin: Pose,
    effort: Option<f64>,
) -> Joint {
    let limit = match effort {
        Some(effort) => JointLimit {
            lower: -std::f64::consts::PI,
            upper: std::f64::consts::PI,
            effort,
            velocity: VELOCITY_LIMIT,
            ..JointLimit::default()
        },
        None => JointLimit::default(),
    };
    Joint {
        name: name.into(),
        joint_type: kind,
        origin,
        parent: LinkName {
            link: parent.into(),
        },
        child: LinkName { link: child.into() },
        axis: Axis {
            xyz: Vec3([0.0, 0.0, 1.0]),
        },
        limit,
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    }
}

/// The arm `p` with actuator limits `torque_limit` (N m) as a URDF robot
/// named `name`.
pub fn robot(name: &str, p: &ArmParams, torque_limit: [f64; 3]) -> Robot {
    let [a1, a2, a3] = p.lengths;
    let grey = [0.6, 0.6, 0.65, 1.0];
    let blue = [0.2, 0.45, 0.8, 1.0];
    let mut links = vec![
        link(BASE, Inertial::default(), Vec::new()),
        link(
            "link1",
            rod(p.link1_mass, a1, 2, p.hub_inertia[0]),
            vec![cylinder(a1, 2, "grey", grey)],
        ),
    ];
    let mut joints = vec![
        joint(
            JOINTS[0],
            JointType::Revolute,
            BASE,
            "link1",
            pose([0.0; 3], [0.0; 3]),
            Some(torque_limit[0]),
        ),
        joint(
            JOINTS[1],
            JointType::Revolute,
            "link1",
            &segment(2, 0),
            pose([0.0, 0.0, a1], [FRAC_PI_2, 0.0, 0.0]),
            Some(torque_limit[1]),
        ),
    ];
    for (i, (l, length)) in [(2usize, a2), (3, a3)].into_iter().enumerate() {
        if l == 3 {
            // Link 3 hangs from link 2's end, in tree order.
            links.push(link(&segment(2, SEGMENTS), Inertial::default(), Vec::new()));
            joints.push(joint(
                JOINTS[2],
                JointType::Revolute,
                &segment(2, SEGMENTS),
                &segment(3, 0),
                pose([0.0; 3], [0.0; 3]),
                Some(torque_limit[2]),
            ));
        }
        let piece = length / SEGMENTS as f64;
        let mass = p.rho_a[i] * piece;
        for k in 0..SEGMENTS {
            let hub = if k == 0 { p.hub_inertia[i + 1] } else { 0.0 };
            links.push(link(
                &segment(l, k),
                rod(mass, piece, 0, hub),
                vec![cylinder(piece, 0, "blue", blue)],
            ));
            joints.push(joint(
                &flex_joint(l, k + 1),
                JointType::Floating,
                &segment(l, k),
                &segment(l, k + 1),
                pose([piece, 0.0, 0.0], [0.0; 3]),
                None,
            ));
        }
    }
    links.push(Link {
        name: segment(3, SEGMENTS),
        inertial: Inertial {
            mass: Mass {
                value: p.payload_mass,
            },
            ..Inertial::default()
        },
        visual: vec![Visual {
            name: None,
            origin: pose([0.0; 3], [0.0; 3]),
            geometry: Geometry::Sphere {
                radius: PAYLOAD_RADIUS,
            },
            material: material("orange", [0.95, 0.55, 0.1, 1.0]),
        }],
        collision: Vec::new(),
    });
    Robot {
        name: name.into(),
        links,
        joints,
        materials: Vec::new(),
        version: None,
    }
}

/// The URDF text of scenario `s`'s arm (the plant's), with its torque
/// limits.
///
/// # Errors
/// The scenario does not build, or the URDF does not serialize.
pub fn urdf(s: &Scenario) -> Result<String> {
    let cfg = s.to_config()?;
    let robot = robot("flexloop_arm", &cfg.plant, cfg.safety.torque_limit);
    let body = urdf_rs::write_to_string(&robot).context("cannot write the URDF")?;
    Ok(format!("<?xml version=\"1.0\"?>\n{body}\n"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

    /// The pose of every link from the URDF's joints at joint angles `q`
    /// (floating joints at their origins), by the URDF's own rules:
    /// child = parent · origin(xyz, rpy) · Rot(axis, angle).
    pub(crate) fn forward(robot: &Robot, q: [f64; 3]) -> Vec<(String, Isometry3<f64>)> {
        let mut poses = vec![(BASE.to_string(), Isometry3::identity())];
        for j in &robot.joints {
            let parent = poses
                .iter()
                .find(|p| p.0 == j.parent.link)
                .map(|p| p.1)
                .expect("joints in tree order");
            let [r, pi, y] = j.origin.rpy.0;
            let origin = Isometry3::from_parts(
                Translation3::from(Vector3::from(j.origin.xyz.0)),
                UnitQuaternion::from_euler_angles(r, pi, y),
            );
            let angle = JOINTS
                .iter()
                .position(|n| *n == j.name)
                .map_or(0.0, |i| q[i]);
            let axis = nalgebra::Unit::new_normalize(Vector3::from(j.axis.xyz.0));
            let turn = Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&axis, angle),
            );
            poses.push((j.child.link.clone(), parent * origin * turn));
        }
        poses
    }

    #[test]
    fn the_urdf_reads_back_and_its_rigid_kinematics_are_the_models() {
        let s = Scenario::preset("paper-case1").unwrap();
        let text = urdf(&s).unwrap();
        let robot = urdf_rs::read_from_string(&text).unwrap();
        assert_eq!(robot.joints.len(), 3 + 2 * SEGMENTS);
        assert_eq!(robot.links.len(), 1 + 1 + 2 * SEGMENTS + 2);
        let cfg = s.to_config().unwrap();
        let arm = flexloop_model::FlexArm::<2, 19, 16>::new(cfg.plant).unwrap();
        for q in [[0.0, 0.0, 0.0], [0.3, -0.4, 1.1], [-2.9, 1.2, -0.7]] {
            let poses = forward(&robot, q);
            let tip = poses.iter().find(|p| p.0 == "tip").unwrap().1;
            let mut x = nalgebra::SVector::<f64, 19>::zeros();
            x.fixed_rows_mut::<3>(0).copy_from_slice(&q);
            let want = arm.tip_position(&x);
            assert!(
                (tip.translation.vector - want).norm() < 1e-12,
                "{q:?}: {} against {want}",
                tip.translation.vector
            );
            // Every segment's frame is the model's cross-section frame.
            for (l, link) in [
                (2, flexloop_model::FlexLink::Link2),
                (3, flexloop_model::FlexLink::Link3),
            ] {
                let len = cfg.plant.lengths[l - 1];
                for k in 0..=SEGMENTS {
                    let (o, r) = arm.point_frame(&x, link, len * k as f64 / SEGMENTS as f64);
                    let p = poses.iter().find(|p| p.0 == segment(l, k)).unwrap().1;
                    assert!((p.translation.vector - o).norm() < 1e-12);
                    assert!((p.rotation.to_rotation_matrix().matrix() - r).norm() < 1e-12);
                }
            }
        }
        let j = |n: &str| robot.joints.iter().find(|j| j.name == n).unwrap();
        assert_eq!(j("joint2").limit.effort, cfg.safety.torque_limit[1]);
        assert!(matches!(j("link3_flex4").joint_type, JointType::Floating));
        let tip = robot.links.iter().find(|l| l.name == "tip").unwrap();
        assert_eq!(tip.inertial.mass.value, cfg.plant.payload_mass);
    }
}
