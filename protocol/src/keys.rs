//! Key expressions: `biomim/<service>/<instance>/...` and `biomim/alive/<service>/<instance>`.
//! Built and parsed only here (ARCHITECTURE.md, "The bus").

/// Root of every key.
pub const ROOT: &str = "biomim";

/// Service names as they appear in keys and in `biomim service NAME`.
pub mod service {
    pub const GA_COORDINATOR: &str = "ga-coordinator";
    pub const GA_WORKER: &str = "ga-worker";
    pub const DASHBOARD: &str = "dashboard";
    pub const ROUTER: &str = "router";
}

/// Liveliness token of one running instance.
pub fn alive(service: &str, instance: &str) -> String {
    format!("{ROOT}/alive/{service}/{instance}")
}

/// All liveliness tokens of one service (`*` for every service).
pub fn alive_all(service: &str) -> String {
    format!("{ROOT}/alive/{service}/*")
}

/// Parses `biomim/alive/<service>/<instance>` into `(service, instance)`.
pub fn parse_alive(key: &str) -> Option<(&str, &str)> {
    let mut parts = key.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some(ROOT), Some("alive"), Some(s), Some(i), None) if !s.is_empty() && !i.is_empty() => Some((s, i)),
        _ => None,
    }
}

/// Queryable answering a [`crate::status::Status`].
pub fn status(service: &str, instance: &str) -> String {
    format!("{ROOT}/{service}/{instance}/status")
}

/// Every status queryable.
pub const STATUS_ALL: &str = "biomim/*/*/status";

/// Queryable of a GA worker: an [`crate::ga::EvalBatch`] in, an [`crate::ga::EvalResult`] out.
pub fn ga_worker_eval(instance: &str) -> String {
    format!("{ROOT}/{}/{instance}/eval", service::GA_WORKER)
}

/// Per-generation [`crate::ga::GenerationReport`]s of one coordinator and run.
pub fn ga_progress(instance: &str, run_id: &str) -> String {
    format!("{ROOT}/{}/{instance}/progress/{run_id}", service::GA_COORDINATOR)
}

/// Progress of every coordinator and run.
pub const GA_PROGRESS_ALL: &str = "biomim/ga-coordinator/*/progress/*";

/// The [`crate::ga::StepSummary`] published when a staged step ends, and the
/// [`crate::ga::RunSummary`] when the whole fit ends.
pub fn ga_step_done(instance: &str, run_id: &str) -> String {
    format!("{ROOT}/{}/{instance}/step/{run_id}", service::GA_COORDINATOR)
}
pub fn ga_run_done(instance: &str, run_id: &str) -> String {
    format!("{ROOT}/{}/{instance}/done/{run_id}", service::GA_COORDINATOR)
}
/// Every GA coordinator data topic (progress, step, done) of every run: one subscriber keeps
/// their order.
pub const GA_TOPICS_ALL: &str = "biomim/ga-coordinator/*/*/*";
pub const GA_STEP_DONE_ALL: &str = "biomim/ga-coordinator/*/step/*";
pub const GA_RUN_DONE_ALL: &str = "biomim/ga-coordinator/*/done/*";

/// Parses a `biomim/<service>/<instance>/<topic>/<run_id>` data key into `(instance, run_id)`.
pub fn parse_run_key<'a>(key: &'a str, service: &str, topic: &str) -> Option<(&'a str, &'a str)> {
    let mut parts = key.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some(ROOT), Some(s), Some(i), Some(t), Some(r), None) if s == service && t == topic => Some((i, r)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alive_round_trip() {
        let k = alive(service::GA_WORKER, "w1");
        assert_eq!(k, "biomim/alive/ga-worker/w1");
        assert_eq!(parse_alive(&k), Some(("ga-worker", "w1")));
        assert_eq!(parse_alive("biomim/alive/ga-worker"), None);
        assert_eq!(parse_alive("biomim/alive/ga-worker/w1/x"), None);
        assert_eq!(parse_alive("other/alive/a/b"), None);
    }

    #[test]
    fn run_keys() {
        let k = ga_progress("c0", "run-1");
        assert_eq!(parse_run_key(&k, service::GA_COORDINATOR, "progress"), Some(("c0", "run-1")));
        assert_eq!(parse_run_key(&k, service::GA_COORDINATOR, "done"), None);
        assert_eq!(ga_worker_eval("w2"), "biomim/ga-worker/w2/eval");
        assert_eq!(status("ga-worker", "w2"), "biomim/ga-worker/w2/status");
    }
}
