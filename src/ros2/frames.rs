//! The arm's frames in one recorded state, as the transforms of the URDF's
//! joints ([`super::urdf`]): each child link's pose in its parent's, from
//! the plant's own kinematics (the cross-section frames of
//! [`FlexArm::point_frame`]), so the bent links are the plant's.

use super::urdf::{self, SEGMENTS};
use anyhow::{Context, Result};
use flexloop_model::{ArmParams, FlexArm, FlexLink};
use flexloop_msgs::PeriodRecord;
use nalgebra::{Isometry3, Matrix3, Rotation3, SVector, Translation3, UnitQuaternion, Vector3};

/// One joint's transform: the child's pose in the parent's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct JointPose {
    /// Parent link (the TF parent frame).
    pub parent: String,
    /// Child link.
    pub child: String,
    /// The child's pose in the parent's frame.
    pub pose: Isometry3<f64>,
}

/// The frames of an arm of a given mesh.
pub trait ArmFrames {
    /// Every joint's transform in state `r`, in the URDF's joint order; a
    /// record of another mesh is drawn undeformed.
    fn joint_poses(&self, r: &PeriodRecord) -> Vec<JointPose>;
}

/// The frames of the arm `params` meshed with `elements` per link.
///
/// # Errors
/// A mesh the model is not built for, or parameters it refuses.
pub fn arm_frames(params: ArmParams, elements: usize) -> Result<Box<dyn ArmFrames>> {
    flexloop_model::with_mesh!(elements, built(params))
}

fn built<const NE: usize, const D: usize, const N: usize>(
    params: ArmParams,
) -> Result<Box<dyn ArmFrames>> {
    let arm = FlexArm::<NE, D, N>::new(params).context("the plant's arm")?;
    // The URDF is a chain: its joints' parents and children, in order, are
    // the links from the base to the tip, named once here.
    let robot = urdf::robot("", &params, [0.0; 3]);
    let mut chain: Vec<String> = robot.joints.iter().map(|j| j.child.link.clone()).collect();
    chain.insert(0, urdf::BASE.to_string());
    Ok(Box::new(Arm { arm, chain }))
}

struct Arm<const NE: usize, const D: usize, const N: usize> {
    arm: FlexArm<NE, D, N>,
    /// The URDF's links from the base to the tip.
    chain: Vec<String>,
}

fn isometry(o: Vector3<f64>, r: Matrix3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(o),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

impl<const NE: usize, const D: usize, const N: usize> ArmFrames for Arm<NE, D, N> {
    fn joint_poses(&self, r: &PeriodRecord) -> Vec<JointPose> {
        let mut q = SVector::<f64, D>::zeros();
        q.fixed_rows_mut::<3>(0).copy_from_slice(&r.q);
        if r.n_flex as usize == N && N <= r.qf.len() {
            q.fixed_rows_mut::<N>(3).copy_from_slice(&r.qf[..N]);
        }
        let lengths = self.arm.params().lengths;
        // World poses along the chain: the base, link 1 turned by q1, then
        // each segment's cross section of links 2 and 3 (link 2's end is
        // the frame link 3 hangs from).
        let mut world = vec![
            Isometry3::identity(),
            Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), r.q[0]),
            ),
        ];
        for (l, link) in [(2usize, FlexLink::Link2), (3, FlexLink::Link3)] {
            for k in 0..=SEGMENTS {
                let x = lengths[l - 1] * k as f64 / SEGMENTS as f64;
                let (o, rot) = self.arm.point_frame(&q, link, x);
                world.push(isometry(o, rot));
            }
        }
        debug_assert_eq!(world.len(), self.chain.len());
        self.chain
            .windows(2)
            .zip(world.windows(2))
            .map(|(names, poses)| JointPose {
                parent: names[0].clone(),
                child: names[1].clone(),
                pose: poses[0].inverse() * poses[1],
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    /// The joints' transforms chained from the base give the plant's tip,
    /// bent or not, and follow the URDF's tree; undeformed, joint 2's is
    /// the URDF's origin turned by q2.
    #[test]
    fn the_transforms_chain_to_the_plants_tip_and_follow_the_urdf() {
        let s = Scenario::preset("paper-case1").unwrap();
        let cfg = s.to_config().unwrap();
        let frames = arm_frames(cfg.plant, cfg.plant_elements).unwrap();
        let arm = FlexArm::<2, 19, 16>::new(cfg.plant).unwrap();
        let robot = urdf_rs::read_from_string(&super::urdf::urdf(&s).unwrap()).unwrap();
        let mut r = PeriodRecord {
            q: [0.4, -0.2, 0.9],
            n_flex: 16,
            ..PeriodRecord::default()
        };
        for bend in [0.0, 2e-3] {
            r.qf[4] = bend;
            r.qf[13] = -bend;
            r.qf[7] = bend / 3.0;
            let poses = frames.joint_poses(&r);
            assert_eq!(poses.len(), robot.joints.len());
            let mut chained = Isometry3::identity();
            for (p, j) in poses.iter().zip(&robot.joints) {
                assert_eq!((&p.parent, &p.child), (&j.parent.link, &j.child.link));
                chained *= p.pose;
            }
            let mut x = SVector::<f64, 19>::zeros();
            x.fixed_rows_mut::<3>(0).copy_from_slice(&r.q);
            x.fixed_rows_mut::<16>(3).copy_from_slice(&r.qf[..16]);
            let tip = arm.tip_position(&x);
            assert!((chained.translation.vector - tip).norm() < 1e-12, "{bend}");
            let j2 = &poses[1].pose;
            if bend == 0.0 {
                let want = UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0)
                    * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), r.q[1]);
                assert!(j2.rotation.angle_to(&want) < 1e-12);
                assert!(
                    (j2.translation.vector - Vector3::new(0.0, 0.0, cfg.plant.lengths[0])).norm()
                        < 1e-12
                );
            }
        }
    }
}
