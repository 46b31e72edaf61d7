//! Third-party clients against the running system: zenoh-cli lists every service's status,
//! an eclipse-zenoh script puts malformed payloads on the service keys (the services survive and
//! count them), `biomim status` prints the table, Ctrl-C stops the run cleanly, and the saved
//! recording passes `rerun rrd verify`.

mod common;
use common::*;
use std::time::Duration;

#[test]
fn third_party_clients_against_a_running_system() {
    let dir = temp_dir("bus");
    let ep = endpoint(free_port());
    let run_dir = dir.join("run");
    let rd = run_dir.display().to_string();
    // The paper's default run: long enough (about a minute) to probe while it works.
    let mut run = Proc::biomim(&dir, "run", &["run", "--listen", &ep, "--run-dir", &rd]);
    wait_for(Duration::from_secs(60), "the first generation", &[&run], || {
        run.stderr().contains("GA worker joined").then_some(())?;
        std::fs::metadata(run_dir.join("checkpoint.json")).ok().map(|_| ())
    });
    std::thread::sleep(Duration::from_secs(1));

    // zenoh-cli (PyPI zenoh-cli 0.7.0) lists every running service's status.
    let zenoh = venv_bin("zenoh");
    let mut cli = Proc::spawn(&dir, "zenoh-cli", &zenoh, &["--connect", &ep, "get", "-s", "biomim/**", "--decoder", "json"]);
    assert_eq!(cli.wait(Duration::from_secs(60)), 0, "{}", cli.logs());
    let mut services = std::collections::BTreeMap::new();
    for line in cli.stdout().lines().filter(|l| l.trim_start().starts_with('{')) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("zenoh-cli printed {line}: {e}"));
        if v["kind"] == "status" {
            assert_eq!(v["schema"], 1);
            *services.entry(v["body"]["service"].as_str().unwrap_or_default().to_string()).or_insert(0) += 1;
        }
    }
    assert_eq!(services.get("ga-coordinator"), Some(&1), "{services:?}\n{}", cli.logs());
    assert_eq!(services.get("ga-worker"), Some(&2), "{services:?}\n{}", cli.logs());
    assert_eq!(services.get("dashboard"), Some(&1), "{services:?}\n{}", cli.logs());

    // `biomim status` from another process.
    let mut st = Proc::biomim(&dir, "status", &["status", "--connect", &ep]);
    assert_eq!(st.wait(Duration::from_secs(30)), 0, "{}", st.logs());
    let table = st.stdout();
    for svc in ["ga-coordinator", "ga-worker", "dashboard"] {
        assert!(table.contains(svc), "status table lacks {svc}:\n{table}");
    }

    // eclipse-zenoh puts malformed payloads on the service keys.
    let python = venv_bin("python");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/malformed.py");
    let run_id = "run";
    let mut py = Proc::spawn(&dir, "malformed.py", &python, &[script, &ep, run_id]);
    assert_eq!(py.wait(Duration::from_secs(180)), 0, "{}\n{}", py.logs(), run.logs());
    let report: serde_json::Value = serde_json::from_str(py.stdout().trim()).expect("malformed.py prints JSON");
    assert!(report["errors"]["genome too short"].as_str().unwrap_or_default().contains("hex digits"), "{report}");
    // The kind of each refusal: a problem it was not sent is the coordinator's to send again; a
    // genome of the wrong length for its step passes the batch's checks and fails its scoring;
    // the rest are bad batches.
    for (name, refusal) in report["refusals"].as_object().expect("refusals") {
        let want = match name.as_str() {
            "a problem_id the worker was never sent" => "unknown_problem",
            "genome too short" => "failed",
            _ => "bad_batch",
        };
        assert_eq!(refusal, want, "{name}: {report}");
    }
    assert_eq!(report["refusals"].as_object().map(|o| o.len()), Some(10), "{report}");
    assert!(run.is_running(), "the run died under malformed input\n{}", run.logs());

    // Ctrl-C: a clean stop with a resumable checkpoint and a valid recording.
    run.signal(2);
    let code = run.wait(Duration::from_secs(60));
    assert_eq!(code, 130, "{}", run.logs());
    assert!(run.stderr().contains("resume with --resume"), "{}", run.logs());
    let rerun = venv_bin("rerun");
    let rrd = run_dir.join("run.rrd").display().to_string();
    let mut verify = Proc::spawn(&dir, "rerun-verify", &rerun, &["rrd", "verify", &rrd]);
    assert_eq!(verify.wait(Duration::from_secs(120)), 0, "{}", verify.logs());
}

#[test]
fn status_with_nobody_at_its_endpoint_says_so() {
    // Nothing listens on a free port. A client-mode session fails to open there; a peer-mode one
    // opens anyway (zenoh retries its endpoints), and an empty table would read "nothing running".
    let dir = temp_dir("status-nobody");
    let ep = endpoint(free_port());
    for mode in ["peer", "client"] {
        let mut st = Proc::biomim(&dir, "status", &["status", "--mode", mode, "--connect", &ep, "--timeout", "0.5"]);
        assert_eq!(st.wait(Duration::from_secs(30)), 1, "{mode}: {}", st.logs());
        assert!(st.stderr().contains(&ep), "{mode}: the error names the endpoint: {}", st.logs());
        assert!(!st.stdout().contains("no live biomim service"), "{mode}: {}", st.logs());
    }
}
