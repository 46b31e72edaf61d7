//! The distributed GA across real processes: a router, a coordinator and two workers of the real
//! binary on loopback, one worker crashing mid-batch; the result must equal a one-process run
//! with the same seed, bit for bit.

mod common;
use common::*;
use std::time::Duration;

/// Small but not trivial: 5 staged steps × 5 generations × 120 genomes.
const FIT: &[&str] = &["--generations", "5", "--population", "120", "--seed", "42", "--no-compare", "--no-walk-step"];
/// `biomim run` here is the GA only.
const GA_ONLY: &[&str] = &["--no-walk", "--no-navigate", "--no-plan"];

fn one_process_run(dir: &std::path::Path) -> serde_json::Value {
    let ep = endpoint(free_port());
    let run_dir = dir.join("single");
    let rd = run_dir.display().to_string();
    let mut args = vec!["run", "--listen", &ep, "--workers", "1", "--run-dir", &rd];
    args.extend_from_slice(FIT);
    args.extend_from_slice(GA_ONLY);
    let mut p = Proc::biomim(dir, "single", &args);
    let code = p.wait(Duration::from_secs(240));
    assert_eq!(code, 0, "one-process run failed\n{}", p.logs());
    results(&run_dir)
}

/// GA worker processes `(instance, extra flags)` with the session flags `client`, once each is
/// serving.
/// Starts coordinator `c1` (with `config`, if any) on the staged fit `fit`, through `client`,
/// into `dir/multi`.
fn start_coordinator(dir: &std::path::Path, config: Option<&str>, client: &[&str], fit: &[&str]) -> (Proc, std::path::PathBuf) {
    let run_dir = dir.join("multi");
    let rd = run_dir.display().to_string();
    let mut cargs = vec!["service", "ga-coordinator"];
    cargs.extend(config);
    cargs.extend_from_slice(&["--instance", "c1", "--run-dir", &rd]);
    cargs.extend_from_slice(client);
    cargs.extend_from_slice(fit);
    (Proc::biomim(dir, "coordinator", &cargs), run_dir)
}

/// The distributed fit equals the one-process run bit for bit: every step's best genome, the
/// evaluation count (none lost or counted twice) and every generation's error statistics.
fn assert_same_fit(reference: &serde_json::Value, multi: &serde_json::Value, logs: &str) {
    assert_eq!(best_genomes(reference), best_genomes(multi), "differs from the one-process run\n{logs}");
    assert_eq!(reference["summary"]["evaluations"], multi["summary"]["evaluations"]);
    for (s1, s2) in reference["steps"].as_array().unwrap().iter().zip(multi["steps"].as_array().unwrap()) {
        assert_eq!(s1["logbook"], s2["logbook"], "logbooks differ for step {}", s1["label"]);
    }
}

fn start_workers(dir: &std::path::Path, client: &[&str], workers: &[(&str, &[&str])]) -> Vec<Proc> {
    let procs: Vec<Proc> = workers
        .iter()
        .map(|(w, extra)| {
            let mut a = vec!["service", "ga-worker", "--instance", w];
            a.extend_from_slice(client);
            a.extend_from_slice(extra);
            Proc::biomim(dir, w, &a)
        })
        .collect();
    wait_for(Duration::from_secs(30), "the workers", &procs.iter().collect::<Vec<_>>(), || procs.iter().all(|w| w.stderr().contains("up (service up")).then_some(()));
    procs
}

#[test]
fn killed_worker_gives_the_same_result_as_one_process() {
    let dir = temp_dir("distributed");
    let reference = one_process_run(&dir);

    let (router, router_ep) = start_router(&dir);
    let client = ["--mode", "client", "--connect", &router_ep];
    // w1 crashes (abort, no reply) on its 4th batch: a worker lost mid-batch.
    let mut w1args = vec!["service", "ga-worker", "--instance", "w1", "--crash-after-batches", "3"];
    w1args.extend_from_slice(&client);
    let mut w1 = Proc::biomim(&dir, "w1", &w1args);
    let mut w2args = vec!["service", "ga-worker", "--instance", "w2"];
    w2args.extend_from_slice(&client);
    let w2 = Proc::biomim(&dir, "w2", &w2args);
    // Both workers serving (their "up" line comes after the eval queryable) before the fit starts,
    // so that w1 gets the batches it is to crash on.
    wait_for(Duration::from_secs(30), "the workers", &[&w1, &w2], || (w1.stderr().contains("w1 up (service up") && w2.stderr().contains("w2 up (service up")).then_some(()));

    let (mut coord, run_dir) = start_coordinator(&dir, None, &client, FIT);
    let code = coord.wait(Duration::from_secs(300));
    let w1_running = w1.is_running();
    let all = [&router, &w1, &w2, &coord];
    let logs = || all.iter().map(|p| p.logs()).collect::<Vec<_>>().join("\n");
    assert_eq!(code, 0, "coordinator failed\n{}", logs());
    assert!(!w1_running, "w1 should have crashed\n{}", logs());
    assert!(w1.stderr().contains("crashing on batch"), "w1 never crashed\n{}", logs());
    assert!(coord.stderr().contains("GA worker lost; batch re-queued"), "the coordinator never re-queued the lost batch\n{}", logs());

    assert_eq!(best_genomes(&reference).len(), 5);
    assert_same_fit(&reference, &results(&run_dir), &logs());
}

#[test]
fn interrupted_run_resumes_to_the_identical_result() {
    let dir = temp_dir("resume");
    let reference = one_process_run(&dir);

    let port = free_port();
    let ep = endpoint(port);
    let run_dir = dir.join("interrupted");
    let rd = run_dir.display().to_string();
    let mut args = vec!["run", "--listen", &ep, "--workers", "1", "--run-dir", &rd];
    args.extend_from_slice(FIT);
    args.extend_from_slice(GA_ONLY);
    let mut p = Proc::biomim(&dir, "first", &args);
    // Interrupt (Ctrl-C) once a few generations are checkpointed.
    let cp = run_dir.join("checkpoint.json");
    wait_for(Duration::from_secs(120), "a checkpoint past step i", &[&p], || {
        let s = std::fs::read_to_string(&cp).ok()?;
        let v: serde_json::Value = serde_json::from_str(&s).ok()?;
        (v["pos"].as_u64()? >= 1).then_some(())
    });
    p.signal(2);
    let code = p.wait(Duration::from_secs(60));
    assert_eq!(code, 130, "an interrupted run exits with 130\n{}", p.logs());
    assert!(p.stderr().contains("resume with --resume"), "{}", p.logs());
    assert!(!run_dir.join("results.json").exists());

    // A flag that would make another run is refused with --resume, naming it.
    let mut bad = Proc::biomim(&dir, "resume-seed", &["run", "--resume", &rd, "--seed", "3"]);
    assert_eq!(bad.wait(Duration::from_secs(30)), 2, "{}", bad.logs());
    assert!(bad.stderr().contains("--seed") && bad.stderr().contains("--resume"), "{}", bad.logs());

    // Resumed without the first run's --no-walk --no-navigate --no-plan: it keeps them
    // (after_fit.json), so it runs no experiment after the fit.
    let port2 = free_port();
    let ep2 = endpoint(port2);
    let mut r = Proc::biomim(&dir, "resumed", &["run", "--listen", &ep2, "--workers", "2", "--resume", &rd]);
    let code = r.wait(Duration::from_secs(240));
    assert_eq!(code, 0, "resume failed\n{}", r.logs());
    assert!(r.stderr().contains("resumed run: after the fit no experiment runs (walking, navigation and TOPS skipped) (as the run was started)"), "{}", r.logs());
    for skipped in ["walk.md", "navigation", "tops"] {
        assert!(!run_dir.join(skipped).exists(), "the resumed run made {skipped}\n{}", r.logs());
    }
    let resumed = results(&run_dir);
    assert_eq!(best_genomes(&reference), best_genomes(&resumed));
    assert_eq!(reference["summary"]["evaluations"], resumed["summary"]["evaluations"]);
}

/// Step (vi) with trials drawn anew each generation (`walk.ga_fresh_trials`) and a final pick
/// (`walk.ga_pick_candidates`): the problem changes every generation and again for the pick,
/// so each must reach every worker. Two worker processes through a router give the one-process
/// run's step (vi) bit for bit, pick and all; the elites are scored again each generation (10
/// genomes × 3 generations = 30 evaluations, where fixed replicas would take 10 + 9 + 9), and
/// every candidate once more in the pick; zenoh-cli, subscribed through the router, gets step
/// (vi)'s summary with the same pick. The default config's drawn slopes (since session 21: 2 a
/// genome a generation, 12 in the pick) come along, drawn alike on every worker.
#[test]
fn fresh_walk_trials_and_the_final_pick_score_alike_on_two_workers_and_one() {
    let dir = temp_dir("fresh-walk");
    let cfg = paper_config(&dir, "fresh.toml", |v| {
        let w = &mut v["walk"];
        (w["ga_fresh_trials"], w["population"], w["generations"], w["ga_trial_s"]) = (true.into(), 10.into(), 3.into(), 2.0.into());
        (w["ga_pick_candidates"], w["ga_pick_trials"]) = (3.into(), 5.into());
    });
    let cfg_s = cfg.display().to_string();
    // The fit of FIT (a network that stands long enough for the walks to differ).
    let fit = ["--generations", "5", "--population", "120", "--seed", "42", "--no-compare"];

    let ep = endpoint(free_port());
    let single = dir.join("single");
    let sd = single.display().to_string();
    let mut args = vec!["run", cfg_s.as_str(), "--listen", &ep, "--workers", "1", "--run-dir", &sd];
    args.extend_from_slice(&fit);
    args.extend_from_slice(GA_ONLY);
    let mut p = Proc::biomim(&dir, "single", &args);
    assert_eq!(p.wait(Duration::from_secs(240)), 0, "one-process run failed\n{}", p.logs());

    let (router, router_ep) = start_router(&dir);
    let client = ["--mode", "client", "--connect", router_ep.as_str()];
    // A third-party client reads the step summaries, the pick's among them, off the bus.
    let zenoh = venv_bin("zenoh");
    let mut cli = Proc::spawn(&dir, "zenoh-cli", &zenoh, &["--connect", &router_ep, "subscribe", "-k", "biomim/ga-coordinator/*/step/*", "--decoder", "json"]);
    // It listens once a probe put on its keys comes back (the run's summaries must not beat it).
    wait_for(Duration::from_secs(60), "zenoh-cli to subscribe", &[&cli], || {
        let mut put = Proc::spawn(&dir, "zenoh-put", &zenoh, &["--connect", &router_ep, "put", "-k", "biomim/ga-coordinator/probe/step/probe", "-v", r#"{"probe": 1}"#]);
        put.wait(Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(200));
        cli.stdout().contains("probe").then_some(())
    });
    let workers = start_workers(&dir, &client, &[("w1", &[]), ("w2", &[])]);
    let (mut coord, multi) = start_coordinator(&dir, Some(&cfg_s), &client, &fit);
    let code = coord.wait(Duration::from_secs(300));
    let logs = || [&router, &coord].into_iter().chain(&workers).map(|p| p.logs()).collect::<Vec<_>>().join("\n");
    assert_eq!(code, 0, "coordinator failed\n{}", logs());

    let (a, b) = (results(&single), results(&multi));
    let vi = |r: &serde_json::Value| r["steps"].as_array().unwrap().iter().find(|s| s["label"] == "vi").cloned().expect("step vi");
    let (va, vb) = (vi(&a), vi(&b));
    // Steps (i)–(v): 120, then 108 bred a generation (12 elites kept); step (vi): every genome,
    // then the pick's candidates (3 of the last generation's and the hall of fame's others).
    let fitted = 5 * (120 + 4 * 108);
    let pick: biomim_protocol::ga::Pick = serde_json::from_value(va["pick"].clone()).expect("step vi's pick");
    let n = pick.candidates.len() as u64;
    assert!((3..=3 + 10).contains(&n), "{n} candidates");
    assert_eq!(a["summary"]["evaluations"].as_u64(), Some(fitted + 30 + n), "elites re-scored each generation, each candidate once more");
    assert_eq!(va["logbook"].as_array().unwrap().len(), 3, "the pick is no generation");
    assert_eq!(pick.trials, 5);
    assert_eq!((pick.slope_deg, pick.drawn_slopes_deg.len()), (6.0, 12), "the default's slope trials, drawn ones too");
    let w = &pick.candidates[pick.winner];
    assert_eq!((va["best_genome"].as_str(), va["best_error"].as_f64()), (Some(w.genome.as_str()), Some(w.pick_error)), "the winner is step vi's best");
    assert!(pick.candidates.iter().all(|c| c.pick_error >= w.pick_error), "the winner has the lowest pick error: {pick:?}");
    assert!(pick.candidates.iter().any(|c| c.pick_error != c.ga_error), "the pick's trials are not the generations': {pick:?}");
    let spread = va["logbook"][0]["max"].as_f64().unwrap() - va["logbook"][0]["min"].as_f64().unwrap();
    assert!(spread > 0.01, "the genomes walked alike; the comparison would be empty: {va}");
    assert_eq!((&va["best_genome"], &va["logbook"], &va["pick"]), (&vb["best_genome"], &vb["logbook"], &vb["pick"]), "two workers differ from one\n{}", logs());
    assert_eq!(best_genomes(&a), best_genomes(&b));
    assert_eq!(a["summary"]["evaluations"], b["summary"]["evaluations"]);
    // The worker processes said the simulated seconds their batches walked (the watchdog's
    // unit in step (vi)): at most every trial of every evaluation walked to its 2 s end.
    let said = coord.stderr().lines().find(|l| l.contains("the workers walked")).map(str::to_string).unwrap_or_else(|| panic!("no seconds walked\n{}", logs()));
    let walked: f64 = said.split("walked ").nth(1).and_then(|r| r.split(' ').next()).and_then(|x| x.parse().ok()).unwrap_or_else(|| panic!("{said}"));
    let trials = 30.0 * (3.0 + 2.0 + 2.0) + n as f64 * (5.0 + 2.0 + 12.0);
    assert!(walked > 0.0 && walked <= trials * 2.0 + 0.5, "{walked} simulated s of at most {trials} trials of 2 s: {said}");
    // zenoh-cli got step (vi)'s summary with the pick the run folder has.
    cli.stop(Duration::from_secs(30));
    let summaries: Vec<serde_json::Value> = cli
        .stdout()
        .lines()
        .filter(|l| l.trim_start().starts_with('{'))
        .filter_map(|l| serde_json::from_str(l).ok())
        .filter(|v: &serde_json::Value| v["kind"] == "ga.step_summary")
        .collect();
    let on_bus = summaries.iter().find(|v| v["body"]["label"] == "vi").unwrap_or_else(|| panic!("no step vi summary from zenoh-cli:\n{}", cli.logs()));
    assert_eq!(on_bus["body"]["pick"], vb["pick"], "the pick on the bus is the run folder's");
    assert_eq!(on_bus["body"]["best_genome"], vb["best_genome"]);
}

/// The coordinator's watchdog (`distribution.batch_timeout_s`): a slow worker's queued batches
/// are waited for, because their clock starts when the worker can start them; a worker that
/// takes batches and never answers (alive all the while) has them re-sent to the others. Three
/// workers through a router, three batches in flight each: w1 sleeps 25 ms per genome (a batch,
/// at most 8 genomes, takes at most 0.2 s; a generation's first batches have 7, so its third
/// batch in flight is answered about 0.53 s after it was sent), w2 is healthy, w3 answers one
/// batch and then stalls. The timeout is 0.45 s: timed from the sending, w1's third batches
/// would be re-sent. The result must equal the one-process run, bit for bit.
#[test]
fn slow_worker_is_waited_for_and_stalled_worker_replaced() {
    let dir = temp_dir("watchdog");
    let reference = one_process_run(&dir);
    let cfg = paper_config(&dir, "watchdog.toml", |v| {
        // Batches of at most 8 genomes: w1's take at most 0.2 s, under the timeout even before
        // the coordinator has measured a cost.
        let d = &mut v["distribution"];
        (d["batch_timeout_s"], d["batch_size"], d["in_flight"]) = (0.45.into(), 8.into(), 3.into());
    });
    let cfg_s = cfg.display().to_string();

    let (router, router_ep) = start_router(&dir);
    let client = ["--mode", "client", "--connect", router_ep.as_str()];
    let faults: [(&str, &[&str]); 3] = [("w1", &["--delay-per-genome-ms", "25"]), ("w2", &[]), ("w3", &["--stall-after-batches", "1"])];
    let workers = start_workers(&dir, &client, &faults);
    let (mut coord, run_dir) = start_coordinator(&dir, Some(&cfg_s), &client, FIT);
    let code = coord.wait(Duration::from_secs(300));
    let logs = || [&router, &coord].into_iter().chain(&workers).map(|p| p.logs()).collect::<Vec<_>>().join("\n");
    assert_eq!(code, 0, "coordinator failed\n{}", logs());
    assert!(workers[2].stderr().contains("stalling from batch"), "w3 never stalled\n{}", logs());
    let err = coord.stderr();
    let requeued: Vec<&str> = err.lines().filter(|l| l.contains("re-queued")).collect();
    assert!(requeued.iter().any(|l| l.contains("no answer from w3")), "the stalled worker's batches were never re-sent\n{}", logs());
    assert!(!requeued.iter().any(|l| l.contains("w1")), "the slow worker's queued batches were re-sent: {requeued:#?}\n{}", logs());
    // Who answered what (the report's worker list): w3 its one batch, w1 a share.
    let report = std::fs::read_to_string(run_dir.join("report.md")).unwrap();
    assert!(report.contains("`w3 (1 batches)`"), "w3 answered other than its one batch\n{report}");
    assert!(report.contains("`w1 ("), "the slow worker got no work\n{report}");

    assert_same_fit(&reference, &results(&run_dir), &logs());
}

/// Every batch takes longer than `batch_timeout_s` and the coordinator has measured no cost
/// yet (as a resumed run's coordinator on a loaded machine, session 9): w1 and w2 sleep 10 ms
/// a genome, so a batch of 8 takes 80 ms against a 50 ms timeout. Each first batch is re-queued;
/// its late answer must still count (its errors, and its time as the cost the watchdog learns),
/// or the fit re-queues batch after batch and never ends a generation. The result must equal
/// the one-process run, bit for bit.
#[test]
fn late_answers_count_when_every_batch_outlasts_the_timeout() {
    let dir = temp_dir("late-answers");
    let reference = one_process_run(&dir);
    let cfg = paper_config(&dir, "late.toml", |v| {
        let d = &mut v["distribution"];
        (d["batch_timeout_s"], d["batch_size"], d["in_flight"]) = (0.05.into(), 8.into(), 2.into());
    });
    let cfg_s = cfg.display().to_string();
    let (router, router_ep) = start_router(&dir);
    let client = ["--mode", "client", "--connect", router_ep.as_str()];
    let slow: &[&str] = &["--delay-per-genome-ms", "10"];
    let workers = start_workers(&dir, &client, &[("w1", slow), ("w2", slow)]);
    let (mut coord, run_dir) = start_coordinator(&dir, Some(&cfg_s), &client, FIT);
    // About 25 s of the workers' sleeping; without the late answers it never ends.
    let code = coord.wait(Duration::from_secs(150));
    let logs = || [&router, &coord].into_iter().chain(&workers).map(|p| p.logs()).collect::<Vec<_>>().join("\n");
    assert_eq!(code, 0, "coordinator failed or never finished\n{}", logs());
    let err = coord.stderr();
    assert!(err.contains("re-queued: no answer from"), "no batch outlasted the timeout: the test tested nothing\n{}", logs());
    assert!(err.contains("late answer to a re-queued batch"), "no late answer was recorded\n{}", logs());
    assert_same_fit(&reference, &results(&run_dir), &logs());
}

/// A step whose score is broken (every answer from batch 3 on has errors of −1, which the
/// coordinator rejects, as when session 14's heading term first scored negative): the
/// coordinator gives up after `GENOME_FAILURES_MAX` failed evaluations of a genome with an error
/// that names the step, the genome and the way back (`--resume`), instead of re-queuing it for
/// ever; the worker keeps serving.
#[test]
fn a_genome_that_fails_on_every_evaluation_stops_the_run_with_its_cause() {
    let dir = temp_dir("broken-score");
    let (router, router_ep) = start_router(&dir);
    let client = ["--mode", "client", "--connect", router_ep.as_str()];
    let broken: &[&str] = &["--negative-errors-after-batches", "2"];
    let mut workers = start_workers(&dir, &client, &[("w1", broken)]);
    let (mut coord, run_dir) = start_coordinator(&dir, None, &client, FIT);
    let code = coord.wait(Duration::from_secs(120));
    let worker_serving = workers[0].is_running();
    let logs = || [&router, &coord].into_iter().chain(&workers).map(|p| p.logs()).collect::<Vec<_>>().join("\n");
    assert_ne!(code, 0, "the coordinator finished on rejected answers\n{}", logs());
    assert!(workers[0].stderr().contains("answering errors of -1"), "the fault was never injected\n{}", logs());
    let err = coord.stderr();
    assert!(err.contains("an error is negative"), "no answer was rejected\n{}", logs());
    let stop = err.lines().find(|l| l.contains("failed 3 evaluations")).unwrap_or_else(|| panic!("no stop naming the genome\n{}", logs()));
    assert!(stop.contains("step i generation 0: genome") && stop.contains("w1") && stop.contains("--resume"), "{stop}");
    assert!(!run_dir.join("results.json").exists());
    assert!(worker_serving, "the worker died with the run\n{}", logs());
    let all = logs();
    workers[0].signal(15);
    assert_eq!(workers[0].wait(Duration::from_secs(30)), 0, "{all}");
}
