//! The planner service's pure request handler: a [`PlanRequest`] in, a [`PlanReply`] or a
//! [`PlanError`] out. The Zenoh queryable (`biomim/tops-planner/<instance>/plan`,
//! [`biomim_protocol::tops::plan`]) is wired by the lead in the binary: decode the request
//! with `biomim_protocol::decode`, call [`handle_request`], reply with `encode(&reply)`, or on
//! error `reply_err` with `encode(&failure(&request_id, &err))`, and go on serving.
//!
//! No input makes this panic: every request field is checked ([`PlanRequest::check_fields`],
//! then [`Task::new`]), every solver checks its own result, and the reply is validated before it
//! is returned.

use crate::evaluate::monte_carlo_share;
use crate::experiment::{plan_model, table_row, TopsSeeds};
use crate::task::Task;
use crate::tops::TopsSettings;
use crate::PlanError;
use biomim_protocol::tops::{PlanFailure, PlanReply, PlanRequest};
use biomim_protocol::Message;

/// Largest Monte Carlo workload of one request (rollouts × steps; about 10 s).
pub const MAX_ROLLOUT_STEPS: u64 = 50_000_000;

/// Plans the requested model on the requested task (module docs). TOPS uses two starts
/// (minimum jerk and a straight reach) here; the experiment uses three.
pub fn handle_request(req: &PlanRequest) -> Result<PlanReply, PlanError> {
    req.check_fields().map_err(|e| PlanError::InvalidTask { field: e.field, reason: e.reason })?;
    let task = Task::new(&req.task)?;
    let work = req.monte_carlo_rollouts as u64 * task.n_e as u64;
    if work > MAX_ROLLOUT_STEPS {
        return Err(PlanError::InvalidTask {
            field: "monte_carlo_rollouts".into(),
            reason: format!("{} rollouts of {} steps is {work} simulated steps, above {MAX_ROLLOUT_STEPS}", req.monte_carlo_rollouts, task.n_e),
        });
    }
    let out = plan_model(&task, req.model, req.alpha, &TopsSettings::default(), TopsSeeds::Quick)?;
    let (row, _) = table_row(&task, &out, req.alpha);
    let monte_carlo = (req.monte_carlo_rollouts > 0).then(|| monte_carlo_share(&task, &out.commands, req.monte_carlo_rollouts, req.seed, row.task_achievement));
    let reply = PlanReply {
        request_id: req.request_id.clone(),
        model: req.model,
        alpha: req.alpha,
        noise_k: task.k,
        energy_ref_n2m2: task.energy_ref,
        path_dt_s: out.path.dt_s,
        hand_m: out.path.hand_m,
        speed_mps: out.path.speed_mps,
        commands_nm: out.commands,
        row,
        monte_carlo,
        solver: out.solver,
    };
    reply.validate().map_err(|e| PlanError::SolverFailed { model: req.model.label(), reason: format!("the reply failed its own validation: {e}") })?;
    Ok(reply)
}

/// The error reply for a failed request.
pub fn failure(request_id: &str, err: &PlanError) -> PlanFailure {
    let (field, category) = match err {
        PlanError::InvalidTask { field, .. } => (Some(field.clone()), "invalid_task"),
        PlanError::Infeasible(_) => (None, "infeasible"),
        PlanError::SolverFailed { .. } => (None, "solver_failed"),
    };
    PlanFailure { request_id: request_id.to_string(), field, category: category.into(), error: err.to_string() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use biomim_protocol::tops::{TaskSpec, TrajectoryModel};
    use biomim_protocol::{decode, encode};

    fn request(model: TrajectoryModel) -> PlanRequest {
        PlanRequest { request_id: "t1".into(), task: TaskSpec::paper(), model, alpha: 5.0, monte_carlo_rollouts: 500, seed: 3 }
    }

    #[test]
    fn good_requests_get_valid_replies() {
        for m in [
            TrajectoryModel::MinimumJerk,
            TrajectoryModel::MinimumTorqueChange,
            TrajectoryModel::MinimumCommandedTorqueChange,
            TrajectoryModel::MinimumVariance,
            TrajectoryModel::Tops,
        ] {
            let reply = handle_request(&request(m)).unwrap();
            assert_eq!(reply.model, m);
            assert_eq!(reply.request_id, "t1");
            let bytes = encode(&reply);
            let back: PlanReply = decode(&bytes).unwrap();
            assert_eq!(back.row.model, reply.row.model);
            let mc = reply.monte_carlo.unwrap();
            assert_eq!(mc.rollouts, 500);
            assert!(reply.row.cost.is_finite() && reply.row.energy_term > 0.0);
            assert_eq!(reply.commands_nm.len(), 100);
            assert_eq!(reply.solver.status, "solved");
        }
    }

    /// Bad and infeasible tasks are errors that say what is wrong, and the handler goes on.
    #[test]
    fn bad_and_infeasible_tasks_are_errors() {
        let mut r = request(TrajectoryModel::MinimumJerk);
        r.task.timing.t_e_s = 0.3;
        let e = handle_request(&r).unwrap_err();
        let f = failure(&r.request_id, &e);
        assert_eq!(f.field.as_deref(), Some("task.timing.t_e_s"));
        assert_eq!(f.category, "invalid_task");
        assert!(f.error.contains("t_f_s"), "{}", f.error);
        // A target that leaves the workspace.
        let mut r = request(TrajectoryModel::MinimumTorqueChange);
        r.task.target.offset_m = [0.7, 0.0];
        let f = failure("x", &handle_request(&r).unwrap_err());
        assert_eq!(f.field.as_deref(), Some("task.target"));
        assert!(f.error.contains("workspace"), "{}", f.error);
        // A command limit no plan can respect: infeasible (for MV the tracking part already
        // exceeds it; the Clarabel certificate case is tested in `mv`).
        let mut r = request(TrajectoryModel::MinimumVariance);
        r.task.command_limit_nm = Some(0.5);
        let f = failure("x", &handle_request(&r).unwrap_err());
        assert_eq!(f.category, "infeasible", "{}", f.error);
        let mut r = request(TrajectoryModel::MinimumJerk);
        r.task.command_limit_nm = Some(0.5);
        let f = failure("x", &handle_request(&r).unwrap_err());
        assert_eq!(f.category, "infeasible");
        assert!(f.error.contains("command_limit_nm"));
        // Garbage numbers.
        let mut r = request(TrajectoryModel::Tops);
        r.alpha = f64::NAN;
        assert!(matches!(handle_request(&r), Err(PlanError::InvalidTask { field, .. }) if field == "alpha"));
        let mut r = request(TrajectoryModel::Tops);
        r.task.noise.k = Some(-1.0);
        assert!(matches!(handle_request(&r), Err(PlanError::InvalidTask { .. })));
        // Too much work: TOPS on 2000 steps, 200 000 rollouts of 1000 steps.
        let mut r = request(TrajectoryModel::Tops);
        r.task.timing.dt_s = 0.0005;
        assert!(matches!(handle_request(&r), Err(PlanError::InvalidTask { field, .. }) if field == "task.timing.dt_s"));
        let mut r = request(TrajectoryModel::MinimumJerk);
        r.task.timing.dt_s = 0.001;
        r.monte_carlo_rollouts = 200_000;
        assert!(matches!(handle_request(&r), Err(PlanError::InvalidTask { field, .. }) if field == "monte_carlo_rollouts"));
        // MV without noise is not a minimum-variance problem.
        let mut r = request(TrajectoryModel::MinimumVariance);
        r.task.noise.k = Some(0.0);
        assert!(matches!(handle_request(&r), Err(PlanError::InvalidTask { field, .. }) if field == "task.noise.k"));
        // The handler still serves after the failures.
        assert!(handle_request(&request(TrajectoryModel::MinimumJerk)).is_ok());
        // Failures encode as valid messages.
        let fb: PlanFailure = decode(&encode(&f)).unwrap();
        assert_eq!(fb.category, "infeasible");
    }
}
