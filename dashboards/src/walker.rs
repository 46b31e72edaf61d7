//! Rerun logging of the walker (issue 3): its segments in 3-D, every joint's angle against its
//! CPG target, foot contacts and forces, and the CPG's neuron outputs, on the `sim_time` timeline.
//! Fed tick by tick, from the bus (the dashboard service) or from an in-process trial.

use anyhow::{anyhow, Result};
use biomim_protocol::physics::{JointTargets, WalkerState};

pub use biomim_protocol::physics::JOINTS;

pub struct WalkRecorder {
    rec: rerun::RecordingStream,
    prefix: String,
    every: u64,
}

impl WalkRecorder {
    /// Logs under `walk/<trial>/…` into `rrd`; every `every`-th tick.
    pub fn new(run_id: &str, rrd: &std::path::Path, trial: &str, every: u64) -> Result<Self> {
        let rec = rerun::RecordingStreamBuilder::new(crate::rerun_bridge::APP_ID).recording_id(run_id).save(rrd).map_err(|e| anyhow!("rerun file {}: {e}", rrd.display()))?;
        Self::with_stream(rec, trial, every)
    }

    /// Logs under `walk/<trial>/…` into `rrd` and to every live target (a viewer spawned or
    /// connected to; `biomim run --rerun`): the walk shows live while it is walked.
    pub fn with_targets(run_id: &str, rrd: &std::path::Path, targets: &[crate::RerunTarget], trial: &str, every: u64) -> Result<Self> {
        let rec = crate::GaDashboard::new(run_id, Some(rrd.to_path_buf()), targets)?.stream();
        Self::with_stream(rec, trial, every)
    }

    /// Logs into an existing stream (the dashboard service's).
    pub fn with_stream(rec: rerun::RecordingStream, trial: &str, every: u64) -> Result<Self> {
        rec.log_static("walk", &rerun::ViewCoordinates::RIGHT_HAND_Y_UP())?;
        // Entity paths: one chunk of [a-z0-9_] for the trial.
        let slug: String = trial.chars().map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '_' }).collect();
        Ok(Self { rec, prefix: format!("walk/{slug}"), every: every.max(1) })
    }

    /// The entity prefix, `walk/<trial>`.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// Logs a tick; targets from `t` (in-process) or the state's applied targets (from the bus).
    pub fn log(&self, s: &WalkerState, t: Option<&JointTargets>) -> Result<()> {
        let bodies = &s.bodies;
        let targets: &[f64] = t.map(|t| t.targets.as_slice()).unwrap_or(&s.applied_targets);
        if s.tick % self.every != 0 {
            return Ok(());
        }
        let rec = &self.rec;
        let p = &self.prefix;
        rec.set_duration_secs("sim_time", s.time_s);
        let centers: Vec<[f32; 3]> = bodies.iter().map(|b| b.pos).collect();
        let halves: Vec<[f32; 3]> = bodies.iter().map(|b| b.half_size).collect();
        let quats: Vec<rerun::components::RotationQuat> = bodies.iter().map(|b| rerun::components::RotationQuat(rerun::datatypes::Quaternion::from_xyzw(b.rot))).collect();
        let labels: Vec<String> = bodies.iter().map(|b| b.name.clone()).collect();
        rec.log(format!("{p}/body"), &rerun::Boxes3D::from_centers_and_half_sizes(centers, halves).with_quaternions(quats).with_labels(labels))?;
        for (i, j) in JOINTS.iter().enumerate() {
            rec.log(format!("{p}/joints/{j}/angle"), &rerun::Scalars::new([s.angles[i].to_degrees()]))?;
            if let Some(x) = targets.get(i) {
                rec.log(format!("{p}/joints/{j}/target"), &rerun::Scalars::new([x.to_degrees()]))?;
            }
        }
        // The free biped's hip ab/adduction and, with `hip_rotation`, hip rotation (not network
        // joints: the coronal balance and the heading servo drive them).
        let pairs: [(&[&str; 2], &[f64], Option<&Vec<f64>>); 2] =
            [(&["hip_abduction_r", "hip_abduction_l"], &s.abduction, t.map(|t| &t.abduction)), (&["hip_rotation_r", "hip_rotation_l"], &s.rotation, t.map(|t| &t.rotation))];
        for (names, angles, targets) in pairs {
            for (k, j) in names.iter().enumerate() {
                if let Some(a) = angles.get(k) {
                    rec.log(format!("{p}/joints/{j}/angle"), &rerun::Scalars::new([a.to_degrees()]))?;
                }
                if let Some(x) = targets.and_then(|t| t.get(k)) {
                    rec.log(format!("{p}/joints/{j}/target"), &rerun::Scalars::new([x.to_degrees()]))?;
                }
            }
        }
        for (k, side) in ["right", "left"].iter().enumerate() {
            let f = &s.feet[k];
            rec.log(format!("{p}/feet/{side}/force_n"), &rerun::Scalars::new([f.heel_force + f.toe_force]))?;
            rec.log(format!("{p}/feet/{side}/contact"), &rerun::Scalars::new([f64::from(u8::from(f.heel || f.toe))]))?;
        }
        for (i, y) in t.map(|t| t.neurons.as_slice()).unwrap_or(&[]).iter().enumerate() {
            let (joint, kind) = (JOINTS.get(i / 2).copied().unwrap_or("?"), if i % 2 == 0 { "e" } else { "f" });
            rec.log(format!("{p}/neurons/{joint}/{kind}"), &rerun::Scalars::new([*y]))?;
        }
        rec.log(format!("{p}/pelvis_height_m"), &rerun::Scalars::new([s.pelvis_height_m]))?;
        Ok(())
    }

    pub fn finish(self) -> Result<()> {
        self.rec.flush_blocking().map_err(|e| anyhow!("rerun flush: {e}"))?;
        Ok(())
    }
}
