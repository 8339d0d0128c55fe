//! The controller's task: the map from the plant's mesh to the law's, the
//! plausibility check, the law and the hold after a safe-mode stop, one
//! state at a time, with no I/O and no clock.

use crate::config::{RunConfig, build_controller};
use anyhow::Result;
use flexloop_control::{Command, Compensator, Controller, Real, Stage, StepFlags};
use flexloop_model::{Measurement, MeshMap};
use flexloop_msgs::{PLANT_STOPPED, PlantState};

/// What the controller computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Law {
    /// The paper's two-stage law in f64 (the project's).
    #[default]
    F64,
    /// The same law cast to f32 once at construction: the law for a
    /// single-precision FPU (docs/embedding.md).
    F32,
    /// Zero torque for every state (`flexloop bench`: the loop's cost
    /// without the law's).
    Null,
}

/// The controller's work for one state, whatever runs it (the offline
/// simulation, the controller process's loop, a test): a state in, a
/// torque out, or none for a state it rejects. No allocation, no I/O, no
/// clock.
///
/// Built once per run by [`controller_task`], where the controller's mesh
/// and scalar are dispatched; behind it every call is one virtual call.
///
/// ```
/// use flexloop_control::PaperCase;
/// use flexloop_msgs::PlantState;
/// use flexloop_node::RunConfig;
/// use flexloop_node::task::{Law, Start, controller_task, plant_task};
///
/// let cfg = RunConfig::of_case(PaperCase::MassLowStiffHighRobust, 1, 1e-3, 1);
/// let mut ctrl = controller_task(&cfg, Law::F64).unwrap();
/// let mut st = PlantState::default();
/// plant_task(&cfg, Start::StaticDeflection).unwrap().state(0, &mut st);
/// let cmd = ctrl.step(&st).expect("a plausible state is answered");
/// assert!(cmd.torque.iter().all(|v| v.is_finite()));
/// st.q[0] = f64::NAN;
/// assert!(ctrl.step(&st).is_none(), "a corrupt state is not");
/// ```
pub trait ControllerTask: Send {
    /// Coordinates of the plant's state the task reads (3 + 8 NE of the
    /// plant's mesh).
    fn plant_coords(&self) -> usize;

    /// The torque for `st`, or `None` if the state is not plausible
    /// ([`state_is_plausible`]; not answered: the plant's watchdog takes
    /// over if it lasts). After a safe-mode stop (`PLANT_STOPPED`) the
    /// law holds the arm at the state's hold point instead of following
    /// the path.
    fn step(&mut self, st: &PlantState) -> Option<Command>;

    /// The compensator's boundary-layer width at `phi`, rad/s^2 (0
    /// without a compensator).
    fn layer_width(&self, phi: f64) -> f64;

    /// Why the task can answer no more states (its law's board is gone:
    /// [`super::pil`]); `None` while it can. The controller's loop then
    /// ends, as a controller that died would.
    fn failure(&self) -> Option<&'static str> {
        None
    }

    /// The link's hops of the last [`ControllerTask::step`]'s answer, on
    /// the controller's clock, when the law runs on a board
    /// ([`super::pil`]) and they are known (not for a state sent again);
    /// `None` otherwise.
    fn link_hops(&self) -> Option<flexloop_link::Hops> {
        None
    }
}

/// The controller's task for `cfg`, at its mesh, computing `law`.
///
/// # Errors
/// A configuration the crates refuse (meshes, gains, a trajectory the
/// model cannot follow).
pub fn controller_task(cfg: &RunConfig, law: Law) -> Result<Box<dyn ControllerTask>> {
    cfg.validate()?;
    fn build<const NE: usize, const D: usize, const N: usize>(
        cfg: &RunConfig,
        law: Law,
    ) -> Result<Box<dyn ControllerTask>> {
        let (ctrl, map) = build_controller::<NE, D, N>(cfg)?;
        let coords = cfg.plant_coords();
        Ok(match law {
            Law::F64 => Box::new(ControllerSide::new(ctrl, map, coords, false)),
            Law::F32 => Box::new(ControllerSide::new(ctrl.cast::<f32>(), map, coords, false)),
            Law::Null => Box::new(ControllerSide::new(ctrl, map, coords, true)),
        })
    }
    flexloop_model::with_mesh!(cfg.controller_elements, build(cfg, law))
}

/// A state of `n` coordinates is acceptable if its values are finite and
/// within physical range: angles and deflections of at most 1e3 (rad or
/// m), rates of at most 1e6, the tip within 1e3 m.
pub fn state_is_plausible(st: &PlantState, n: usize) -> bool {
    let ok = |v: &[f64], lim: f64| v.iter().all(|x| x.is_finite() && x.abs() <= lim);
    let n = n.min(st.q.len());
    st.t.is_finite()
        && ok(&st.hold_q, 1e3)
        && ok(&st.q[..n], 1e3)
        && ok(&st.qd[..n], 1e6)
        && ok(&st.tip, 1e3)
        && ok(&st.tip_vel, 1e6)
}

/// What the law sees of `st`, into `m`, if the state is plausible
/// ([`state_is_plausible`] over `plant_coords`): joints, the end point,
/// and the deflections at the law's nodes. The mapping cannot fail for a
/// state of the plant's size (the runtime checks `n_coords`); on failure
/// the law sees the last values.
pub(super) fn sense<const D: usize>(
    map: &MeshMap<D>,
    st: &PlantState,
    plant_coords: usize,
    m: &mut Measurement<D>,
) -> bool {
    if !state_is_plausible(st, plant_coords) {
        return false;
    }
    let _ = map.measurement(&st.q, &st.qd, st.tip, st.tip_vel, m);
    true
}

/// [`ControllerTask`] at one mesh and scalar.
struct ControllerSide<const NE: usize, const D: usize, const N: usize, T: Real> {
    ctrl: Controller<NE, D, N, T>,
    /// The plant's coordinates to the controller's (its nodes among the
    /// plant's).
    map: MeshMap<D>,
    plant_coords: usize,
    /// The measurement handed to the law (reused).
    m: Measurement<D>,
    null: bool,
}

impl<const NE: usize, const D: usize, const N: usize, T: Real> ControllerSide<NE, D, N, T> {
    fn new(
        ctrl: Controller<NE, D, N, T>,
        map: MeshMap<D>,
        plant_coords: usize,
        null: bool,
    ) -> Self {
        Self {
            ctrl,
            map,
            plant_coords,
            m: Measurement::zeros(),
            null,
        }
    }
}

impl<const NE: usize, const D: usize, const N: usize, T: Real> ControllerTask
    for ControllerSide<NE, D, N, T>
{
    fn plant_coords(&self) -> usize {
        self.plant_coords
    }

    fn step(&mut self, st: &PlantState) -> Option<Command> {
        if !sense(&self.map, st, self.plant_coords, &mut self.m) {
            return None;
        }
        Some(if self.null {
            Command {
                torque: [0.0; 3],
                stage: Stage::Tracking,
                flags: StepFlags::default(),
                phi: 0.0,
                delta_u: [0.0; 3],
            }
        } else if st.flags & PLANT_STOPPED != 0 {
            self.ctrl.hold(&st.hold_q, &self.m)
        } else {
            self.ctrl.step(st.t, &self.m)
        })
    }

    fn layer_width(&self, phi: f64) -> f64 {
        self.ctrl
            .compensator()
            .map_or(0.0, |c: &Compensator<T>| c.layer_width(T::of(phi)).to_f64())
    }
}
