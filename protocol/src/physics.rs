//! Messages and keys of the walking loop (issue 3): the physics simulator service puts the
//! walker's state to the CPG controller once per control tick and applies the targets the
//! controller puts back for that tick (two express puts: a query and its reply cost twice the
//! round trip on this machine, `services/runtime/examples/pingpong.rs`); it also publishes every
//! state, with the bodies' poses, for dashboards.

use crate::{check_finite, check_id, Message};
use serde::{Deserialize, Serialize};

/// How the simulator holds the biped's segments together (rapier3d's two joint kinds).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Joints {
    /// Impulse joints: every segment has 6 coordinates and the joints are constraints the
    /// iterative solver enforces; they give a little under load (the model of the runs made
    /// before this option, hence the default when a file leaves it out).
    #[default]
    Impulse,
    /// Multibody joints: reduced coordinates (one per hinge), like MuJoCo's. The joints hold
    /// exactly and the solver handles only contacts, limits and motors.
    Multibody,
}

pub const PHYSICS: &str = "physics";

/// The joints of the biped and of the CPG network, in the order every joint vector on the bus
/// uses (neuron 2k is joint k's extensor, 2k + 1 its flexor).
pub const JOINTS: [&str; 9] = ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l", "waist_tilt", "waist_obliquity", "waist_rotation"];
pub const CPG_CONTROLLER: &str = "cpg-controller";

/// Where the simulator puts each [`WalkerState`] of run `run_id` for CPG controller
/// `instance`. The run is in the key so that the controller can answer (with a
/// [`TickRejected`]) even a payload it cannot read.
pub fn controller_tick(instance: &str, run_id: &str) -> String {
    format!("biomim/{CPG_CONTROLLER}/{instance}/tick/{run_id}")
}

/// What a CPG controller subscribes to: the ticks of every run ([`controller_tick`]).
pub fn controller_ticks(instance: &str) -> String {
    format!("biomim/{CPG_CONTROLLER}/{instance}/tick/*")
}

/// Where CPG controller `instance` puts its answer to each tick of run `run_id`:
/// [`JointTargets`], or a [`TickRejected`] saying why there are none.
pub fn controller_targets(instance: &str, run_id: &str) -> String {
    format!("biomim/{CPG_CONTROLLER}/{instance}/targets/{run_id}")
}

/// Every state the simulator steps to (telemetry: may drop).
pub fn walker_state(instance: &str, run_id: &str) -> String {
    format!("biomim/{PHYSICS}/{instance}/state/{run_id}")
}

pub const WALKER_STATE_ALL: &str = "biomim/physics/*/state/*";

/// One foot's touch sensors.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FootSense {
    pub heel: bool,
    pub toe: bool,
    pub heel_force: f64,
    pub toe_force: f64,
}

/// The walker's state after a control tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WalkerState {
    pub run_id: String,
    pub tick: u64,
    pub time_s: f64,
    /// Joint angles (rad) and velocities (rad/s) in the order hip_r, knee_r, ankle_r, hip_l,
    /// knee_l, ankle_l, waist_tilt, waist_obliquity, waist_rotation.
    pub angles: Vec<f64>,
    pub velocities: Vec<f64>,
    pub torques: Vec<f64>,
    pub feet: [FootSense; 2],
    pub pelvis_pos: [f64; 3],
    /// Quaternion x, y, z, w.
    pub pelvis_rot: [f64; 4],
    pub pelvis_vel: [f64; 3],
    pub trunk_tilt: f64,
    /// Right and left ankle positions, m (world frame).
    #[serde(default)]
    pub ankles: [[f64; 3]; 2],
    /// Pelvis height above the ground under it, m (on a slope it differs from pelvis_pos's y).
    #[serde(default)]
    pub pelvis_height_m: f64,
    /// Body weight, N (the controller normalises loads by it).
    pub weight_n: f64,
    /// Every body's pose, for drawing.
    #[serde(default)]
    pub bodies: Vec<Body>,
    /// The targets in effect during the tick that led to this state (empty before the first).
    #[serde(default)]
    pub applied_targets: Vec<f64>,
    /// Hip ab/adduction angles, right and left (rad, outward positive): 2 values from the free
    /// biped (which has the joints), none from the sagittal one or older simulators.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub abduction: Vec<f64>,
    /// Hip rotation angles, right and left (rad, external positive): 2 values from a biped with
    /// the joint (`hip_rotation`), none otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rotation: Vec<f64>,
}

/// A body as a box: centre, rotation (x, y, z, w), half extents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Body {
    pub name: String,
    pub pos: [f32; 3],
    pub rot: [f32; 4],
    pub half_size: [f32; 3],
}

impl WalkerState {
    /// The heading ([`heading`]) of the body named `name` (`foot_r`, `foot_l`, …; the state's
    /// `bodies`), NaN when the state has no such body (a state sent without its poses).
    pub fn body_heading(&self, name: &str) -> f64 {
        self.bodies.iter().find(|b| b.name == name).map_or(f64::NAN, |b| heading(b.rot.map(f64::from)))
    }
}

impl Message for WalkerState {
    const KIND: &'static str = "physics.walker_state";
    fn validate(&self) -> Result<(), String> {
        check_id("run_id", &self.run_id)?;
        for (n, v) in [("angles", &self.angles), ("velocities", &self.velocities), ("torques", &self.torques)] {
            if v.len() != 9 {
                return Err(format!("{n} has {} values; the walker has 9 joints", v.len()));
            }
            check_finite(n, v)?;
        }
        check_finite("pelvis_pos", &self.pelvis_pos)?;
        check_finite("pelvis_rot", &self.pelvis_rot)?;
        check_finite("pelvis_vel", &self.pelvis_vel)?;
        check_finite("time_s, trunk_tilt, weight_n", &[self.time_s, self.trunk_tilt, self.weight_n])?;
        for f in &self.feet {
            check_finite("foot forces", &[f.heel_force, f.toe_force])?;
            if f.heel_force < 0.0 || f.toe_force < 0.0 {
                return Err("a foot force is negative".into());
            }
        }
        if !(self.applied_targets.is_empty() || self.applied_targets.len() == 9) {
            return Err(format!("applied_targets has {} values (0 or 9)", self.applied_targets.len()));
        }
        check_finite("applied_targets", &self.applied_targets)?;
        if !(self.abduction.is_empty() || self.abduction.len() == 2) {
            return Err(format!("abduction has {} values (0 or 2)", self.abduction.len()));
        }
        check_finite("abduction", &self.abduction)?;
        if !(self.rotation.is_empty() || self.rotation.len() == 2) {
            return Err(format!("rotation has {} values (0 or 2)", self.rotation.len()));
        }
        check_finite("rotation", &self.rotation)?;
        for b in &self.bodies {
            if b.pos.iter().chain(&b.rot).chain(&b.half_size).any(|x| !x.is_finite()) {
                return Err(format!("body `{}` has a non-finite pose", b.name));
            }
        }
        if self.weight_n <= 0.0 {
            return Err(format!("weight_n = {} must be > 0", self.weight_n));
        }
        Ok(())
    }
}

/// The controller's answer for one tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointTargets {
    pub run_id: String,
    pub tick: u64,
    /// Target angles, rad, the nine joints in `WalkerState` order.
    pub targets: Vec<f64>,
    /// Neuron outputs y_i of the CPG (18), for dashboards.
    pub neurons: Vec<f64>,
    /// Hip ab/adduction targets, right and left (rad, outward positive; not the network's: the
    /// controller's coronal balance). None: held where they were (0 at the start).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub abduction: Vec<f64>,
    /// Hip rotation targets, right and left (rad, external positive; the controller's heading
    /// servo), for a biped with the joint. None: held where they were (0 at the start).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rotation: Vec<f64>,
}

/// A controller's answer to a tick it has no targets for (an unreadable state, a tick out of
/// order): the simulator holds its last targets and counts the rejection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TickRejected {
    pub run_id: String,
    /// The tick, when the state could be read.
    pub tick: Option<u64>,
    pub why: String,
}

impl Message for TickRejected {
    const KIND: &'static str = "physics.tick_rejected";
    fn validate(&self) -> Result<(), String> {
        check_id("run_id", &self.run_id)
    }
}

impl Message for JointTargets {
    const KIND: &'static str = "physics.joint_targets";
    fn validate(&self) -> Result<(), String> {
        check_id("run_id", &self.run_id)?;
        if self.targets.len() != 9 {
            return Err(format!("{} targets; the walker has 9 joints", self.targets.len()));
        }
        check_finite("targets", &self.targets)?;
        if !(self.abduction.is_empty() || self.abduction.len() == 2) {
            return Err(format!("{} abduction targets (0 or 2)", self.abduction.len()));
        }
        check_finite("abduction", &self.abduction)?;
        if !(self.rotation.is_empty() || self.rotation.len() == 2) {
            return Err(format!("{} rotation targets (0 or 2)", self.rotation.len()));
        }
        check_finite("rotation", &self.rotation)?;
        check_finite("neurons", &self.neurons)
    }
}

/// A body's heading (yaw about +Y, rad; the pelvis', a foot's) from its rotation (x, y, z, w): the angle of its
/// forward axis (local +X) on the ground, positive toward −Z (a rotation by ψ about +Y takes +X
/// to (cos ψ, 0, −sin ψ)). 0 while it faces the walk's +X.
pub fn heading(q: [f64; 4]) -> f64 {
    let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
    let fx = 1.0 - 2.0 * (y * y + z * z);
    let fz = 2.0 * (x * z - w * y);
    (-fz).atan2(fx)
}

/// An angle taken into [−π, π): a heading's change from one tick to the next, or its difference
/// from another heading, read as the short way round (a heading passing ±π is a small step, not
/// a turn).
pub fn wrap_angle(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    fn targets(abduction: Vec<f64>) -> JointTargets {
        JointTargets { run_id: "r1".into(), tick: 3, targets: vec![0.0; 9], neurons: vec![], abduction, rotation: vec![] }
    }

    #[test]
    fn rotation_targets_are_none_or_two_finite_values_and_absent_when_none() {
        let with = |rotation: Vec<f64>| JointTargets { rotation, ..targets(vec![]) };
        assert!(with(vec![0.1, -0.1]).validate().is_ok());
        let three = with(vec![0.0; 3]).validate().unwrap_err();
        assert!(three.contains("3 rotation targets"), "{three}");
        assert!(with(vec![0.0, f64::NAN]).validate().unwrap_err().contains("rotation"));
        // JSON: absent when empty (every walker without the joint), read back when present.
        assert!(!serde_json::to_string(&with(vec![])).unwrap().contains("rotation"));
        let back: JointTargets = serde_json::from_str(&serde_json::to_string(&with(vec![0.25, -0.5])).unwrap()).unwrap();
        assert_eq!(back.rotation, vec![0.25, -0.5]);
    }

    #[test]
    fn abduction_targets_are_none_or_two_finite_values() {
        assert!(targets(vec![]).validate().is_ok());
        assert!(targets(vec![0.1, -0.1]).validate().is_ok());
        let three = targets(vec![0.0; 3]).validate().unwrap_err();
        assert!(three.contains("3 abduction targets"), "{three}");
        let nan = targets(vec![f64::NAN, 0.0]).validate().unwrap_err();
        assert!(nan.contains("abduction"), "{nan}");
        // Older messages without the field still decode; an empty one is not written.
        let old: JointTargets = serde_json::from_str(r#"{"run_id":"r1","tick":3,"targets":[0,0,0,0,0,0,0,0,0],"neurons":[]}"#).unwrap();
        assert!(old.abduction.is_empty());
        assert!(!serde_json::to_string(&old).unwrap().contains("abduction"));
    }
}
