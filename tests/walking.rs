//! The walking loop across real processes (issue 3): physics simulator and CPG controller in
//! lockstep over Zenoh (one process, two processes, two clients of a router) give the
//! trajectory of the in-process loop, bit for bit; a controller that
//! dies mid-walk is reported and the walk ends with a clear outcome; bad inputs are errors or
//! counted rejections.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A small GA run (with a small step vi) of the sagittal biped to walk from.
fn small_run(dir: &Path) -> PathBuf {
    small_run_with(dir, |w| w["sagittal"] = true.into())
}

/// A small GA run of the paper config, its `[walk]` table changed by `edit`.
fn small_run_with(dir: &Path, edit: impl FnOnce(&mut toml::Value)) -> PathBuf {
    let cfg = paper_config(dir, "small.toml", |v| {
        (v["ga"]["generations"], v["ga"]["population"]) = (4.into(), 40.into());
        v["cpg"]["compare_structures"] = false.into();
        let w = &mut v["walk"];
        (w["population"], w["generations"], w["ga_trial_s"]) = (8.into(), 2.into(), 4.0.into());
        // From drawn genomes (the default's seed is a free biped's), the GA's own pick (the
        // pick has its own test, tests/distributed_ga.rs), flat trials only and no hip rotation
        // (the default's since session 17; the hip-rotation test below sets its own), so no
        // drawn slopes either (the default's since session 21).
        let t = w.as_table_mut().expect("[walk]");
        for k in ["seed_genome", "ga_pick_candidates", "ga_pick_trials", "hip_rotation", "ga_slope_deg", "ga_drawn_slopes", "ga_pick_drawn_slopes"] {
            t.remove(k);
        }
        // The report's slope sweep, 3 slopes (the default's 48 since session 22).
        t.insert("slope_sweep".into(), 3.into());
        edit(w);
    });
    let run_dir = dir.join("ga");
    let (cfg_s, rd, ep) = (cfg.display().to_string(), run_dir.display().to_string(), endpoint(free_port()));
    let mut p = Proc::biomim(dir, "ga", &["run", &cfg_s, "--listen", &ep, "--run-dir", &rd, "--no-walk", "--no-navigate", "--no-plan"]);
    assert_eq!(p.wait(Duration::from_secs(300)), 0, "{}", p.logs());
    run_dir
}

/// Walks a 3 s trial of the run folder `from` with the simulator and a controller (`instance`)
/// as two processes of the real binary; asserts that it equals the in-process loop bit for
/// bit (`what` names the biped) and returns its trajectory, the simulator's stdout, the
/// controller (still running) and its endpoint.
fn walks_alike_in_two_processes(dir: &Path, from: &str, instance: &str, what: &str) -> (Vec<Vec<f64>>, String, Proc, String) {
    let ep = endpoint(free_port());
    let ctl = Proc::biomim(dir, "controller", &["service", "cpg-controller", "--from", from, "--listen", &ep, "--instance", instance]);
    let (two, reference) = (dir.join("two.json"), dir.join("ref.json"));
    let (two_s, ref_s) = (two.display().to_string(), reference.display().to_string());
    let mut phys = Proc::biomim(
        dir,
        "physics",
        &["service", "physics", "--from", from, "--connect", &ep, "--controller", instance, "--seconds", "3", "--out", &two_s, "--reference-out", &ref_s],
    );
    assert_eq!(phys.wait(Duration::from_secs(120)), 0, "{}\n{}", phys.logs(), ctl.logs());
    let (a, b) = (trajectory(&reference), trajectory(&two));
    assert!(a.len() > 10, "the trial ran {} ticks", a.len());
    assert_eq!(a, b, "two processes differ from the in-process loop ({what})");
    (a, phys.stdout(), ctl, ep)
}

fn trajectory(p: &Path) -> Vec<Vec<f64>> {
    let v: serde_json::Value = serde_json::from_str(&read(p)).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_value(v["trajectory"].clone()).expect("trajectory")
}

/// The free 3-D biped, whose hip ab/adduction the controller drives (coronal balance): the
/// ab/adduction angles and targets travel on the bus, and two processes give the in-process
/// trajectory bit for bit; the hips do ab/adduct.
#[test]
fn the_free_biped_walks_alike_over_the_bus() {
    let dir = temp_dir("walking-free");
    // On rapier's stabilization sweep (the default config's solver until session 16), so that
    // `--friction-in-bias-pass false` below is a solver it was not tuned on.
    let ga = small_run_with(&dir, |w| (w["sagittal"], w["stabilization_iterations"]) = (false.into(), 1.into()));
    let from = ga.display().to_string();
    let (a, stdout, ctl, ep) = walks_alike_in_two_processes(&dir, &from, "cpg-free", "free biped");
    // Columns: pelvis x, y, z, nine joint angles, then the two ab/adduction angles.
    assert!(a.iter().all(|r| r.len() == 14), "trajectory rows of {} values", a[0].len());
    let most = a.iter().map(|r| r[12].abs().max(r[13].abs())).fold(0.0, f64::max);
    assert!(most > 1e-3, "the hips never ab/adducted (largest angle {most} rad)");
    assert!(stdout.contains("deadline misses: 0"), "{stdout}");
    // The same against the same controller process with JSON ticks (`--lockstep-codec json`):
    // the controller answers in JSON, and the walk equals the in-process loop that passes
    // through JSON too (serde_json may change a last digit, so not necessarily the one above).
    let (two_j, ref_j) = (dir.join("two-json.json"), dir.join("ref-json.json"));
    let (two_js, ref_js) = (two_j.display().to_string(), ref_j.display().to_string());
    let mut phys = Proc::biomim(
        &dir,
        "physics-json",
        &[
            "service",
            "physics",
            "--from",
            &from,
            "--connect",
            &ep,
            "--controller",
            "cpg-free",
            "--seconds",
            "3",
            "--lockstep-codec",
            "json",
            "--out",
            &two_js,
            "--reference-out",
            &ref_js,
        ],
    );
    assert_eq!(phys.wait(Duration::from_secs(120)), 0, "{}\n{}", phys.logs(), ctl.logs());
    let (aj, bj) = (trajectory(&ref_j), trajectory(&two_j));
    assert_eq!(aj.len(), a.len(), "the JSON walk ran another number of ticks");
    assert_eq!(aj, bj, "two processes with JSON ticks differ from the in-process loop through JSON");
    assert!(phys.stdout().contains("deadline misses: 0") && phys.stdout().contains("rejected replies: 0"), "{}", phys.stdout());
    // The heading servo tried on this walker, tuned without hip rotation (`--heading-servo`):
    // the report says so.
    let mut p = Proc::biomim(&dir, "walk-servo", &["walk", &from, "--seconds", "1", "--sweep", "2", "--heading-servo", "0.5,0.05,0.2"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    let md = read(&ga.join("walk.md"));
    assert!(md.contains("with hip rotation joints") && md.contains("set by `--heading-servo`") && md.contains("the hips turn 0.50 of the way"), "{md}");
    // The walker on rapier's default contact solver, not the one step (vi) tuned it on
    // (`--friction-in-bias-pass false`): the report says so.
    let mut p = Proc::biomim(&dir, "walk-solver", &["walk", &from, "--seconds", "1", "--sweep", "2", "--friction-in-bias-pass", "false"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    let md = read(&ga.join("walk.md"));
    let says = "1 stabilization sweep(s) per physics step, friction solved in the stabilization sweep only (**set by `biomim walk`: step (vi) tuned this walker on 1 stabilization sweep(s), friction solved in every sweep**)";
    assert!(md.contains(says), "{md}");
    // Other slopes than the run's (`--slopes`): one trial each, labelled with its angle (a
    // fraction in full), and the report names the run's own; a slope out of range is refused
    // before any trial, naming the flag and the value.
    let mut p = Proc::biomim(&dir, "walk-slopes", &["walk", &from, "--seconds", "1", "--sweep", "2", "--slopes", "-1.5,2"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    let md = read(&ga.join("walk.md"));
    let slope_rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| slope")).collect();
    assert_eq!(slope_rows.len(), 2, "{md}");
    assert!(slope_rows[0].starts_with("| slope -1.5° from 2 m on") && slope_rows[1].starts_with("| slope +2° from 2 m on"), "{slope_rows:?}");
    assert!(
        md.contains("**set by `biomim walk --slopes`**: -1.5°, +2° (the run's own: -6°, -3°, +0°, +3°, +6°); the run's slope sweep of 3 (`walk.slope_sweep`) not walked."),
        "{md}"
    );
    assert!(!md.contains("| slope sweep") && !md.contains("Slope sweep"), "`--slopes` alone walks no slope sweep (the run's walk.slope_sweep is 3)\n{md}");
    let mut bad = Proc::biomim(&dir, "walk-bad-slope", &["walk", &from, "--seconds", "1", "--slopes", "3,40"]);
    assert_ne!(bad.wait(Duration::from_secs(60)), 0);
    assert!(bad.stderr().contains("--slopes: a slope = 40 must be in [-30, 30]"), "{}", bad.logs());
    // A slope sweep (`--slope-sweep N`) across those slopes' range: N more trials at the
    // midpoints of equal steps, and the report's line on them; a range of one slope is refused
    // before any trial.
    let mut p = Proc::biomim(&dir, "walk-slope-sweep", &["walk", &from, "--seconds", "1", "--sweep", "2", "--slopes", "-1.5,2", "--slope-sweep", "3"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    let md = read(&ga.join("walk.md"));
    let sweep_rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| slope sweep, feedback,")).collect();
    assert_eq!(sweep_rows.len(), 3, "{md}");
    assert!(sweep_rows[1].starts_with("| slope sweep, feedback, +0.250° from 2 m on"), "{sweep_rows:?}");
    let line = md.lines().find(|l| l.starts_with("Slope sweep")).unwrap_or_else(|| panic!("no slope-sweep line\n{md}"));
    assert!(line.contains("onto 3 slopes from 2 m on, evenly from -0.917° to +1.417°") && line.contains(" of 3** walk the whole trial"), "{line}");
    let mut bad = Proc::biomim(&dir, "walk-bad-slope-sweep", &["walk", &from, "--seconds", "1", "--slopes", "3", "--slope-sweep", "2"]);
    assert_ne!(bad.wait(Duration::from_secs(60)), 0);
    assert!(bad.stderr().contains("--slope-sweep 2: the slope trials ([3.0]) span no range to sweep"), "{}", bad.logs());
    // A slope lean tried on this walker, tuned without one (`--slope-lean`): the report says
    // so; one out of range is refused, naming the flag and the value.
    let mut p = Proc::biomim(&dir, "walk-slope-lean", &["walk", &from, "--seconds", "1", "--sweep", "2", "--slope-lean", "0.5"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    let md = read(&ga.join("walk.md"));
    assert!(
        md.contains("Slope lean (beyond the paper): the torso servo's lean moves by 0.5 rad per rad")
            && md.contains("**set by `--slope-lean`: step (vi) tuned this walker with 0**"),
        "{md}"
    );
    let mut bad = Proc::biomim(&dir, "walk-bad-slope-lean", &["walk", &from, "--seconds", "1", "--slope-lean", "-7"]);
    assert_ne!(bad.wait(Duration::from_secs(60)), 0);
    assert!(bad.stderr().contains("--slope-lean -7: the slope lean = -7 must be in [-5, 5]"), "{}", bad.logs());
    // A codec the simulator does not have: a clear error naming it.
    let mut bad = Proc::biomim(&dir, "physics-bad-codec", &["service", "physics", "--from", &from, "--connect", &ep, "--lockstep-codec", "xml"]);
    assert_ne!(bad.wait(Duration::from_secs(30)), 0);
    assert!(bad.stderr().contains("`xml`"), "{}", bad.logs());
}

/// The free biped with hip rotation (`walk.hip_rotation`: a yaw hinge at each hip, driven by the
/// controller's heading servo, whose gains are three more step-(vi) genes): its rotation angles
/// and targets travel in version-2 lockstep frames, and two processes give the in-process
/// trajectory bit for bit, rotation columns included; the walking experiment over the bus
/// gives the in-process report byte for byte, and the report says the biped has the joints.
#[test]
fn the_biped_with_hip_rotation_walks_alike_over_the_bus() {
    let dir = temp_dir("walking-rotation");
    let ga = small_run_with(&dir, |w| {
        w["sagittal"] = false.into();
        w.as_table_mut().expect("[walk]").insert("hip_rotation".into(), true.into());
    });
    let from = ga.display().to_string();
    let results: serde_json::Value = serde_json::from_str(&read(&ga.join("results.json"))).unwrap();
    let vi = results["steps"].as_array().unwrap().iter().find(|s| s["label"] == "vi").expect("step vi");
    // 22 genes of 12 bits: 66 hex digits (the free biped without the joint has 19: 57).
    assert_eq!(vi["best_genome"].as_str().unwrap().len(), 66, "{vi}");
    let (a, stdout, _ctl, _) = walks_alike_in_two_processes(&dir, &from, "cpg-rot", "hip rotation");
    // Columns: pelvis x, y, z, nine joint angles, two ab/adduction, two rotation angles.
    assert!(a.iter().all(|r| r.len() == 16), "trajectory rows of {} values", a[0].len());
    let most = a.iter().map(|r| r[14].abs().max(r[15].abs())).fold(0.0, f64::max);
    assert!(most > 1e-4, "the hips never rotated (largest angle {most} rad)");
    assert!(stdout.contains("deadline misses: 0") && stdout.contains("rejected replies: 0"), "{stdout}");
    let mut p = Proc::biomim(&dir, "walk", &["walk", &from, "--seconds", "2"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    let md = read(&ga.join("walk.md"));
    assert!(md.contains("with hip rotation joints") && md.contains("Hip rotation and heading servo") && !md.contains("set by `--heading-servo`"), "{md}");
    let in_process = read(&ga.join("walk.json"));
    let mut p = Proc::biomim(&dir, "walk-bus", &["walk", &from, "--seconds", "2", "--over-bus", "--in-flight", "3"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    assert_eq!(read(&ga.join("walk.json")), in_process, "the walking experiment with hip rotation over the bus differs from the in-process one");
    // The trace has the rotation columns (and only such a walker's trace has them).
    let csv = dir.join("trace.csv");
    let mut p = Proc::biomim(&dir, "trace", &["walk", &from, "--seconds", "1", "--trace", &csv.display().to_string()]);
    assert_eq!(p.wait(Duration::from_secs(60)), 0, "{}", p.logs());
    let trace = read(&csv);
    assert!(trace.lines().next().unwrap().ends_with(",hip_rotation_r,hip_rotation_r_target,hip_rotation_l,hip_rotation_l_target"), "{}", trace.lines().next().unwrap());
}

#[test]
fn lockstep_walks_alike_in_one_and_two_processes_and_survives_faults() {
    let dir = temp_dir("walking");
    let ga = small_run(&dir);
    let from = ga.display().to_string();

    // One process (simulator and controller over the bus in one process) and the pure loop.
    let (one, reference) = (dir.join("one.json"), dir.join("ref.json"));
    let (one_s, ref_s, ep1) = (one.display().to_string(), reference.display().to_string(), endpoint(free_port()));
    let mut p = Proc::biomim(
        &dir,
        "physics-one",
        &["service", "physics", "--from", &from, "--listen", &ep1, "--local-controller", "--seconds", "6", "--out", &one_s, "--reference-out", &ref_s],
    );
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    // The controller's liveliness token comes only after its tick subscriber: no tick finds nobody.
    assert!(p.stdout().contains("deadline misses: 0"), "{}", p.logs());

    // Two processes.
    let ep2 = endpoint(free_port());
    let ctl = Proc::biomim(&dir, "controller", &["service", "cpg-controller", "--from", &from, "--listen", &ep2, "--instance", "cpg-a"]);
    // The dashboard service records the walker from the bus (telemetry; it only subscribes).
    let rrd = dir.join("walker.rrd");
    let rrd_s = rrd.display().to_string();
    let dash = Proc::biomim(&dir, "dashboard", &["service", "dashboard", "--connect", &ep2, "--rerun", "save", &rrd_s]);
    wait_for(Duration::from_secs(30), "the dashboard", &[&dash], || dash.stderr().contains("service up").then_some(()));
    std::thread::sleep(Duration::from_millis(500));
    let two = dir.join("two.json");
    let two_s = two.display().to_string();
    let mut phys = Proc::biomim(&dir, "physics-two", &["service", "physics", "--from", &from, "--connect", &ep2, "--controller", "cpg-a", "--seconds", "6", "--out", &two_s]);
    assert_eq!(phys.wait(Duration::from_secs(120)), 0, "{}\n{}", phys.logs(), ctl.logs());
    let (a, b, c) = (trajectory(&reference), trajectory(&one), trajectory(&two));
    assert!(a.len() > 10, "the trial ran {} ticks", a.len());
    assert_eq!(a, b, "one process over the bus differs from the in-process loop");
    assert_eq!(a, c, "two processes differ from the in-process loop");
    assert!(phys.stdout().contains("deadline misses: 0"), "{}", phys.stdout());
    // Three start speeds of the sweep in flight at once against the same controller process:
    // each walks as it does alone (its own network in the controller, its own keys), bit for
    // bit, though their ticks interleave on the bus.
    let (sw, sw_ref) = (dir.join("sweep.json"), dir.join("sweep-ref.json"));
    let (sw_s, sw_ref_s) = (sw.display().to_string(), sw_ref.display().to_string());
    let mut phys = Proc::biomim(
        &dir,
        "physics-sweep",
        &[
            "service",
            "physics",
            "--from",
            &from,
            "--connect",
            &ep2,
            "--controller",
            "cpg-a",
            "--seconds",
            "3",
            "--sweep",
            "3",
            "--in-flight",
            "3",
            "--run-id",
            "sw",
            "--out",
            &sw_s,
            "--reference-out",
            &sw_ref_s,
        ],
    );
    assert_eq!(phys.wait(Duration::from_secs(120)), 0, "{}\n{}", phys.logs(), ctl.logs());
    let (got, want): (serde_json::Value, serde_json::Value) = (serde_json::from_str(&read(&sw)).unwrap(), serde_json::from_str(&read(&sw_ref)).unwrap());
    let (got, want) = (got.as_array().expect("a list of walks"), want.as_array().expect("a list of references"));
    assert_eq!((got.len(), want.len()), (3, 3), "walks of the sweep");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(w["run_id"], format!("sw-{i}"));
        let (g, w) = (&g["trajectory"], &w["trajectory"]);
        assert!(g.as_array().is_some_and(|a| a.len() > 10), "walk {i} ran {g}");
        assert_eq!(g, w, "walk {i} of three in flight differs from the same start walked alone in-process");
    }
    assert_ne!(want[0]["trajectory"], want[2]["trajectory"], "the sweep's starts walked alike");
    assert_eq!(phys.stdout().matches("deadline misses: 0, rejected replies: 0").count(), 3, "{}", phys.stdout());
    assert!(phys.stdout().contains("3 walkers in flight"), "{}", phys.stdout());
    drop(ctl);
    let mut dash = dash;
    dash.signal(2);
    assert_eq!(dash.wait(Duration::from_secs(30)), 0, "{}", dash.logs());
    let size = std::fs::metadata(&rrd).map(|m| m.len()).unwrap_or(0);
    assert!(size > 10_000, "walker recording is {size} bytes\n{}", dash.logs());
    // The simulator puts the full state only while someone subscribes (a matching listener):
    // the dashboard, subscribed before the walk, got it, tick for tick (a put may drop under
    // congestion, so at least half).
    let states: u64 = dash.stderr().lines().find_map(|l| l.split("dashboard: ").nth(1)?.split(' ').next()?.parse().ok()).unwrap_or(0);
    assert!(2 * states as usize >= c.len(), "the dashboard got {states} walker states of {} ticks\n{}", c.len(), dash.logs());
    let mut verify = Proc::spawn(&dir, "rerun-verify", &venv_bin("rerun"), &["rrd", "verify", &rrd_s]);
    assert_eq!(verify.wait(Duration::from_secs(120)), 0, "{}", verify.logs());

    // As on separate hosts: simulator and controller are clients of a `biomim router`.
    let (router, router_ep) = start_router(&dir);
    let client = ["--mode", "client", "--connect", router_ep.as_str()];
    let mut args = vec!["service", "cpg-controller", "--from", &from, "--instance", "cpg-r"];
    args.extend(client);
    let ctl_r = Proc::biomim(&dir, "controller-routed", &args);
    let routed = dir.join("routed.json");
    let routed_s = routed.display().to_string();
    let mut args = vec!["service", "physics", "--from", &from, "--controller", "cpg-r", "--seconds", "6", "--out", &routed_s];
    args.extend(client);
    let mut phys = Proc::biomim(&dir, "physics-routed", &args);
    assert_eq!(phys.wait(Duration::from_secs(120)), 0, "{}\n{}\n{}", phys.logs(), ctl_r.logs(), router.logs());
    assert_eq!(a, trajectory(&routed), "through a router differs from the in-process loop");
    assert!(phys.stdout().contains("deadline misses: 0"), "{}", phys.stdout());
    drop((ctl_r, router));

    // A controller that dies (abort, like kill -9) at tick 21.
    let ep3 = endpoint(free_port());
    let ctl = Proc::biomim(&dir, "dying-controller", &["service", "cpg-controller", "--from", &from, "--listen", &ep3, "--instance", "cpg-b", "--crash-after-ticks", "20"]);
    let lost = dir.join("lost.json");
    let lost_s = lost.display().to_string();
    let mut phys = Proc::biomim(
        &dir,
        "physics-lost",
        &["service", "physics", "--from", &from, "--connect", &ep3, "--controller", "cpg-b", "--seconds", "5", "--deadline-ms", "300", "--out", &lost_s],
    );
    assert_eq!(phys.wait(Duration::from_secs(120)), 0, "{}\n{}", phys.logs(), ctl.logs());
    let v: serde_json::Value = serde_json::from_str(&read(&lost)).unwrap();
    let at = v["controller_lost_at"].as_u64().unwrap_or_else(|| panic!("controller loss not reported: {v}\n{}", phys.logs()));
    assert!((21..60).contains(&at), "lost at tick {at}");
    assert!(phys.stdout().contains("controller lost: at tick"), "{}", phys.stdout());
    // Ticks after the loss were simulated with held targets (unless the walker fell first).
    let ticks = v["ticks"].as_u64().unwrap();
    assert!(ticks >= at, "{ticks} ticks, lost at {at}");
    drop(ctl);

    // The same with two walkers in flight: both report the loss and walk out their trials.
    let ep4 = endpoint(free_port());
    let ctl = Proc::biomim(&dir, "dying-controller-2", &["service", "cpg-controller", "--from", &from, "--listen", &ep4, "--instance", "cpg-c", "--crash-after-ticks", "20"]);
    let mut phys = Proc::biomim(
        &dir,
        "physics-lost-2",
        &[
            "service",
            "physics",
            "--from",
            &from,
            "--connect",
            &ep4,
            "--controller",
            "cpg-c",
            "--seconds",
            "3",
            "--sweep",
            "2",
            "--in-flight",
            "2",
            "--deadline-ms",
            "300",
            "--out",
            &lost_s,
        ],
    );
    assert_eq!(phys.wait(Duration::from_secs(120)), 0, "{}\n{}", phys.logs(), ctl.logs());
    let v: serde_json::Value = serde_json::from_str(&read(&lost)).unwrap();
    let walks = v.as_array().expect("a list of walks");
    assert_eq!(walks.len(), 2);
    for w in walks {
        let at = w["controller_lost_at"].as_u64().unwrap_or_else(|| panic!("controller loss not reported: {w}\n{}", phys.logs()));
        assert!((21..60).contains(&at), "lost at tick {at}");
    }
    assert_eq!(phys.stdout().matches("controller lost: at tick").count(), 2, "{}", phys.stdout());
}

/// A benchmark with nothing to measure (no repeat, no worker, no batch, no time) is an error that
/// names the flag, before any work (it ran one repeat, waited 30 s for no worker, or printed
/// an infinite rate).
#[test]
fn a_benchmark_with_nothing_to_measure_names_its_flag() {
    let dir = temp_dir("bench-bad");
    for (args, named) in [
        (vec!["bench", "walk", "--from", "/nonexistent", "--repeats", "0"], "--repeats 0"),
        (vec!["bench", "eval", "--seconds", "0"], "--seconds 0"),
        (vec!["bench", "distributed", "--workers", "0"], "--workers 0"),
        (vec!["bench", "distributed", "--batch-size", "0"], "--batch-size 0"),
        (vec!["bench", "distributed", "--repeats", "0", "--generations", "1"], "--repeats 0"),
    ] {
        let mut p = Proc::biomim(&dir, "bench-bad", &args);
        assert_eq!(p.wait(Duration::from_secs(30)), 1, "{args:?}: {}", p.logs());
        assert!(p.stderr().contains(named), "{named}: {}", p.logs());
    }
}

/// `biomim walk --help` names every phase reset and stance feed the flags take (the protocol's
/// names): its `--phase-reset` value names had lacked `toe_off_knee_right_hip` since session 27.
#[test]
fn the_walk_help_names_every_rule_its_flags_take() {
    use biomim_protocol::ga::{PhaseReset, StanceFeed};
    let dir = temp_dir("walk-help");
    let mut p = Proc::biomim(&dir, "help", &["walk", "--help"]);
    assert_eq!(p.wait(Duration::from_secs(30)), 0, "{}", p.logs());
    let help = p.stdout();
    let values = |flag: &str| -> Vec<String> {
        let line = help.lines().find(|l| l.trim_start().starts_with(flag)).unwrap_or_else(|| panic!("no {flag} in {help}"));
        let names = line.split_once('<').and_then(|(_, r)| r.split_once('>')).unwrap_or_else(|| panic!("no value names: {line}")).0;
        names.split('|').map(str::to_string).collect()
    };
    assert_eq!(values("--phase-reset"), PhaseReset::NAMED.map(|(_, n)| n.to_string()));
    assert_eq!(values("--stance-feed"), StanceFeed::NAMED.map(|(_, n)| n.to_string()));
}

#[test]
fn seconds_no_command_can_take_are_named_errors() {
    // `f64` parses "nan", "inf" and negative numbers; each was a panic (status --timeout nan), a
    // silent clamp (status --timeout -1), clap's "unexpected argument" tip (--seconds -5), a
    // benchmark printing NaN (bench walk --seconds nan), or an error naming no flag.
    let dir = temp_dir("bad-seconds");
    let walker = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/default-walker");
    let out = dir.join("out").display().to_string();
    for (args, named) in [
        (vec!["status", "--timeout", "nan"], "--timeout NaN: must be a number of seconds in (0, 60]"),
        (vec!["status", "--timeout", "-1"], "--timeout -1: must be a number of seconds in (0, 60]"),
        (vec!["walk", walker, "--out", &out, "--seconds", "-5"], "--seconds -5: must be a number of seconds in (0, 3600]"),
        (vec!["service", "physics", "--from", walker, "--local-controller", "--seconds", "inf"], "--seconds inf: must be"),
        (vec!["bench", "walk", "--from", walker, "--seconds", "nan"], "--seconds NaN: must be"),
        (vec!["bench", "eval", "--seconds", "-2"], "--seconds -2: must be"),
    ] {
        let mut p = Proc::biomim(&dir, "bad-seconds", &args);
        assert_eq!(p.wait(Duration::from_secs(30)), 1, "{args:?}: {}", p.logs());
        assert!(p.stderr().contains(named), "{named}: {}", p.logs());
    }
    assert!(!std::path::Path::new(&out).exists(), "a refused walk wrote its report");
}

#[test]
fn bad_inputs_are_clear_errors_or_counted_rejections() {
    let dir = temp_dir("walking-bad");
    // A missing and a corrupt parameter file: a clear error naming the file.
    let mut p = Proc::biomim(&dir, "missing", &["service", "cpg-controller", "--from", "/nonexistent/run"]);
    assert_eq!(p.wait(Duration::from_secs(30)), 1);
    assert!(p.stderr().contains("/nonexistent/run/results.json"), "{}", p.logs());
    let bad = dir.join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(bad.join("results.json"), "{\"summary\": {\"final_params\": [1, 2]}, \"config_toml\": \"\"}").unwrap();
    let bad_s = bad.display().to_string();
    let mut p = Proc::biomim(&dir, "corrupt", &["service", "physics", "--from", &bad_s, "--local-controller"]);
    assert_eq!(p.wait(Duration::from_secs(30)), 1);
    assert!(p.stderr().contains("results.json"), "{}", p.logs());

    // A rogue controller (eclipse-zenoh) answering NaN, 5 targets, the wrong tick, garbage, errors.
    let ga = small_run(&dir);
    let from = ga.display().to_string();
    // A sweep of one start, or no walker in flight: named errors, before any walk.
    for (flags, named) in
        [(["--sweep", "1", "--in-flight", "2"], "--sweep 1"), (["--sweep", "2", "--in-flight", "0"], "--in-flight 0"), (["--sweep", "2", "--in-flight", "65"], "--in-flight 65")]
    {
        let mut args = vec!["service", "physics", "--from", &from, "--local-controller"];
        args.extend(flags);
        let mut p = Proc::biomim(&dir, "physics-bad-sweep", &args);
        assert_eq!(p.wait(Duration::from_secs(30)), 1, "{}", p.logs());
        assert!(p.stderr().contains(named), "{named}: {}", p.logs());
    }
    // A start-speed scale out of range is a named error; two in range trace two different walks.
    let mut p = Proc::biomim(&dir, "trace-bad", &["walk", &from, "--seconds", "1", "--trace", &dir.join("bad.csv").display().to_string(), "--speed-scale", "2"]);
    assert_eq!(p.wait(Duration::from_secs(60)), 1, "{}", p.logs());
    assert!(p.stderr().contains("--speed-scale 2"), "{}", p.logs());
    let traces: Vec<String> = ["1", "0.98"]
        .iter()
        .map(|f| {
            let csv = dir.join(format!("trace-{f}.csv"));
            let mut p = Proc::biomim(&dir, &format!("trace-{f}"), &["walk", &from, "--seconds", "1", "--trace", &csv.display().to_string(), "--speed-scale", f]);
            assert_eq!(p.wait(Duration::from_secs(60)), 0, "{}", p.logs());
            read(&csv)
        })
        .collect();
    assert!(traces[0].lines().count() > 50 && traces[0] != traces[1], "the two start speeds traced the same walk");
    // The walking experiment's report: its goal line and the start-speed sweep between the ±2 %
    // starts, eight trials from eight start speeds (so not one walk eight times).
    let mut p = Proc::biomim(&dir, "walk-report", &["walk", &from, "--seconds", "2"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    let md = read(&ga.join("walk.md"));
    assert!(md.contains("Goal (with feedback, flat"), "{md}");
    assert!(md.contains("Start-speed sweep") && md.contains(" of 8**"), "{md}");
    let v: serde_json::Value = serde_json::from_str(&read(&ga.join("walk.json"))).unwrap();
    let sweep: Vec<&serde_json::Value> = v["rows"].as_array().unwrap().iter().filter(|r| r["trial"].as_str().unwrap().contains("start-speed sweep")).collect();
    assert_eq!(sweep.len(), 8, "{v}");
    let mut distances: Vec<String> = sweep.iter().map(|r| r["metrics"]["distance_m"].to_string()).collect();
    distances.dedup();
    assert!(distances.len() > 1, "the sweep walked one walk: {distances:?}");
    // The same experiment through the physics simulator and CPG controller services over Zenoh
    // (as `biomim run` walks it; three walkers in flight, a controller with the touch feed and
    // one without): the same report, bit for bit, and a recording the rerun CLI reads.
    let in_process = read(&ga.join("walk.json"));
    // The run's slope sweep (walk.slope_sweep = 3 across its slopes' ±6°): three more slope
    // trials at -4°, 0° and +4°, walk.md's line on them.
    let swept: Vec<f64> =
        v["rows"].as_array().unwrap().iter().filter(|r| r["trial"].as_str().unwrap().starts_with("slope sweep")).map(|r| r["metrics"]["slope_deg"].as_f64().unwrap()).collect();
    assert_eq!(swept, [-4.0, 0.0, 4.0], "{v}");
    assert!(md.lines().any(|l| l.starts_with("Slope sweep (feedback, onto 3 slopes from 2 m on, evenly from -4.000° to +4.000°")), "{md}");
    // Its figures: a gait window (angles against targets, the contacts), every trial's
    // distance over time, and the slope trials' distance and time upright, named in the report.
    const FIGURES: [&str; 3] = ["walk_gait.png", "walk_progress.png", "walk_slopes.png"];
    assert!(FIGURES.iter().all(|f| md.contains(&format!("`{f}`"))), "{md}");
    let figures: Vec<Vec<u8>> = FIGURES.iter().map(|f| std::fs::read(ga.join(f)).unwrap_or_default()).collect();
    for (f, b) in FIGURES.iter().zip(&figures) {
        assert!(b.len() > 10_000 && b.starts_with(b"\x89PNG"), "{f}: {} bytes", b.len());
    }
    let mut p = Proc::biomim(&dir, "walk-bus", &["walk", &from, "--seconds", "2", "--over-bus", "--in-flight", "3"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    assert!(p.stderr().contains("(over the bus)"), "{}", p.logs());
    assert_eq!(read(&ga.join("walk.json")), in_process, "the walking experiment over the bus differs from the in-process one");
    for (f, b) in FIGURES.iter().zip(&figures) {
        assert!(std::fs::read(ga.join(f)).unwrap_or_default() == *b, "{f} over the bus differs from the in-process one");
    }
    let rrd_s = ga.join("walk.rrd").display().to_string();
    let mut verify = Proc::spawn(&dir, "rerun-verify-walk", &venv_bin("rerun"), &["rrd", "verify", &rrd_s]);
    assert_eq!(verify.wait(Duration::from_secs(120)), 0, "{}", verify.logs());
    // The report states its ground's width, and every trial's heading and sideways offset.
    assert!(md.contains("The ground is 40 m wide") && md.contains("| heading (°) | heading range (°) | pelvis rotation (°) | sideways (m) |"), "{md}");
    // The recorded walk against the gait data: these 2 s walks have too few strides, and the
    // report says so (a long walk's table: the unit tests, and the README's default run).
    assert!(md.contains("Against the gait data: not compared (flat, feedback: fewer than two strides of each foot from 10 s on"), "{md}");
    assert!(v["against_gait_data"]["not_compared"].as_str().is_some_and(|w| w.contains("fewer than two strides")), "{}", v["against_gait_data"]);
    // The data it compares with are the fit's own (checkpoint.json's), not the config's CSV read
    // anew: a run folder whose config names a CSV that is not here still gets as far as the
    // strides; without its checkpoint the config's CSV is read, and its absence named.
    let moved = dir.join("moved");
    std::fs::create_dir_all(&moved).unwrap();
    let mut results: serde_json::Value = serde_json::from_str(&read(&ga.join("results.json"))).unwrap();
    let cfg = results["config_toml"].as_str().unwrap().replace("csv = \"\"", "csv = \"elsewhere/gait.csv\"");
    assert!(cfg.contains("elsewhere/gait.csv"), "{cfg}");
    results["config_toml"] = cfg.into();
    std::fs::write(moved.join("results.json"), results.to_string()).unwrap();
    std::fs::copy(ga.join("checkpoint.json"), moved.join("checkpoint.json")).unwrap();
    let moved_s = moved.display().to_string();
    for (with_checkpoint, says) in [(true, "fewer than two strides"), (false, "gait.csv elsewhere/gait.csv")] {
        if !with_checkpoint {
            std::fs::remove_file(moved.join("checkpoint.json")).unwrap();
        }
        let mut p = Proc::biomim(&dir, "walk-moved", &["walk", &moved_s, "--seconds", "1", "--sweep", "2"]);
        assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
        let md = read(&moved.join("walk.md"));
        assert!(md.contains("Against the gait data: not compared (flat, feedback: ") && md.contains(says), "{says}: {md}");
    }
    // The pelvis rotation within a stride: a number once two strides follow the first, within
    // the trial's heading range; none (null) before.
    for r in v["rows"].as_array().unwrap() {
        let m = &r["metrics"];
        match (m["strides"].as_u64().unwrap() >= 2, m["pelvis_rotation_rad"].as_f64()) {
            (true, Some(x)) => assert!(x >= 0.0 && x <= m["heading_range_rad"].as_f64().unwrap() + 1e-12, "{r}"),
            (false, None) => {}
            _ => panic!("pelvis rotation against strides: {r}"),
        }
    }
    assert!(sweep.iter().all(|r| r["metrics"]["sideways_max_m"].as_f64().is_some_and(|x| x >= 0.0) && r["metrics"]["off_ground"] == false), "{v}");
    // A wider ground and a 5-start sweep on the command line, said in the report; bad values
    // are named errors.
    let mut p = Proc::biomim(&dir, "walk-wide", &["walk", &from, "--seconds", "1", "--ground-half-width", "100", "--sweep", "5"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    let md = read(&ga.join("walk.md"));
    assert!(md.contains("The ground is 200 m wide") && md.contains("from 5 start speeds every 0.875 %") && md.contains(" of 5**"), "{md}");
    for (flag, value) in [("--sweep", "1"), ("--ground-half-width", "0.5"), ("--stabilization-iterations", "51")] {
        let mut p = Proc::biomim(&dir, "walk-bad-flag", &["walk", &from, "--seconds", "1", flag, value]);
        assert_eq!(p.wait(Duration::from_secs(60)), 1, "{}", p.logs());
        assert!(p.stderr().contains(&format!("{flag} {value}")), "{}", p.logs());
    }
    // The heading servo: three gains in [0, 10], and a biped whose pelvis can yaw (this run's is
    // sagittal).
    for (value, says) in [("1,2", "2 values"), ("1,0,-1", "STEER = -1"), ("1.5,0,0", "YAW = 1.5 must be in [0, 1]"), ("1,0,0", "sagittal")] {
        let mut p = Proc::biomim(&dir, "walk-bad-servo", &["walk", &from, "--seconds", "1", "--heading-servo", value]);
        assert_eq!(p.wait(Duration::from_secs(60)), 1, "{}", p.logs());
        assert!(p.stderr().contains("--heading-servo") && p.stderr().contains(says), "{value}: {}", p.logs());
    }
    // The touch feed's gains (`--feed-gains`): said in the report; three gains in [0, 10].
    let mut p = Proc::biomim(&dir, "walk-feed", &["walk", &from, "--seconds", "1", "--sweep", "2", "--feed-gains", "0.5,0,0.25"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    let md = read(&ga.join("walk.md"));
    assert!(md.contains("feedback hip 0.50, knee 0.00, ankle 0.25 (**set by `--feed-gains`: step (vi) tuned hip "), "{md}");
    for (value, says) in [("1,2", "2 values"), ("1,11,0", "KNEE = 11 must be in [0, 10]"), ("-1,0,0", "HIP = -1")] {
        let flag = format!("--feed-gains={value}");
        let mut p = Proc::biomim(&dir, "walk-bad-feed", &["walk", &from, "--seconds", "1", &flag]);
        assert_eq!(p.wait(Duration::from_secs(60)), 1, "{}", p.logs());
        assert!(p.stderr().contains("--feed-gains") && p.stderr().contains(says), "{value}: {}", p.logs());
    }
    // The knees' factors (`--knees`): said in walk.md with the run's (1 and 1: it has no knee
    // genes), kept in walk.json's tuning; two factors in [0.1, 5].
    let mut p = Proc::biomim(&dir, "walk-knees", &["walk", &from, "--seconds", "1", "--sweep", "2", "--knees", "1.2,1.5"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    let md = read(&ga.join("walk.md"));
    assert!(md.contains("the knees' amplitude ×1.20 and stiffness ×1.50 on top, their targets +0.0° (**set by `--knees`: the run's ×1.00, ×1.00 and +0.0°**)"), "{md}");
    let v: serde_json::Value = serde_json::from_str(&read(&ga.join("walk.json"))).unwrap();
    assert_eq!((v["tuning"]["feedback"]["knee_amplitude"].as_f64(), v["tuning"]["knee_stiffness"].as_f64()), (Some(1.2), Some(1.5)), "{v}");
    assert!(v["tuning"]["feedback"].get("knee_offset").is_none(), "no offset: none written");
    let mut p = Proc::biomim(&dir, "walk-knees-offset", &["walk", &from, "--seconds", "1", "--sweep", "2", "--knees", "1,1,-12.5"]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    let md = read(&ga.join("walk.md"));
    assert!(md.contains("the knees' amplitude ×1.00 and stiffness ×1.00 on top, their targets -12.5° (**set by `--knees`"), "{md}");
    let v: serde_json::Value = serde_json::from_str(&read(&ga.join("walk.json"))).unwrap();
    assert!((v["tuning"]["feedback"]["knee_offset"].as_f64().unwrap() - (-12.5f64).to_radians()).abs() < 1e-15, "{v}");
    for (value, says) in
        [("1", "1 values"), ("1,6", "STIFFNESS = 6 must be in [0.1, 5]"), ("0,1", "AMPLITUDE = 0"), ("1,1,31", "OFFSET_DEG = 31 must be in [-30, 30]"), ("1,1,1,1", "4 values")]
    {
        let flag = format!("--knees={value}");
        let mut p = Proc::biomim(&dir, "walk-bad-knees", &["walk", &from, "--seconds", "1", &flag]);
        assert_eq!(p.wait(Duration::from_secs(60)), 1, "{}", p.logs());
        assert!(p.stderr().contains("--knees") && p.stderr().contains(says), "{value}: {}", p.logs());
    }
    // The touch feed's rule (`--stance-feed`) and the phase reset (`--phase-reset`): each said
    // in walk.md with what the run had, kept in walk.json; an unknown name is named.
    for (flag, key, value, says, run_had, bad, bad_says) in [
        ("--stance-feed", "stance_feed", "phased", "Stance feed: phased (beyond the paper)", "extend", "flexed", r#""flexed" is no stance feed"#),
        ("--phase-reset", "phase_reset", "toe_off", "Phase reset: `toe_off` (beyond the paper): at each toe-off", "none", "heel", r#""heel" is no phase reset"#),
    ] {
        let mut p = Proc::biomim(&dir, &format!("walk{flag}"), &["walk", &from, "--seconds", "1", "--sweep", "2", flag, value]);
        assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
        let md = read(&ga.join("walk.md"));
        assert!(md.contains(says) && md.contains(&format!("**set by `{flag}`: step (vi) tuned this walker with {run_had}**")), "{md}");
        let v: serde_json::Value = serde_json::from_str(&read(&ga.join("walk.json"))).unwrap();
        assert_eq!(v["tuning"]["feedback"][key], value, "{v}");
        let mut p = Proc::biomim(&dir, &format!("walk-bad{flag}"), &["walk", &from, "--seconds", "1", flag, bad]);
        assert_eq!(p.wait(Duration::from_secs(60)), 2, "{}", p.logs());
        assert!(p.stderr().contains(flag) && p.stderr().contains(bad_says), "{}", p.logs());
    }
    // Over the bus: no walker in flight is a named error, and so is a trace (it walks in-process).
    let mut p = Proc::biomim(&dir, "walk-bad-in-flight", &["walk", &from, "--seconds", "1", "--over-bus", "--in-flight", "0"]);
    assert_eq!(p.wait(Duration::from_secs(60)), 1, "{}", p.logs());
    assert!(p.stderr().contains("--in-flight 0"), "{}", p.logs());
    let mut p = Proc::biomim(&dir, "walk-bad-trace", &["walk", &from, "--seconds", "1", "--over-bus", "--trace", &dir.join("t.csv").display().to_string()]);
    assert_eq!(p.wait(Duration::from_secs(60)), 1, "{}", p.logs());
    assert!(p.stderr().contains("--trace") && p.stderr().contains("--over-bus"), "{}", p.logs());
    let ep = endpoint(free_port());
    let python = venv_bin("python");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/rogue_controller.py");
    let rogue = Proc::spawn(&dir, "rogue", &python, &[script, &ep, "rogue"]);
    wait_for(Duration::from_secs(30), "the rogue controller", &[&rogue], || rogue.stdout().contains("up").then_some(()));
    let out = dir.join("rogue.json");
    let out_s = out.display().to_string();
    let mut phys = Proc::biomim(
        &dir,
        "physics-rogue",
        &["service", "physics", "--from", &from, "--connect", &ep, "--controller", "rogue", "--seconds", "1", "--deadline-ms", "1000", "--out", &out_s],
    );
    assert_eq!(phys.wait(Duration::from_secs(120)), 0, "{}\n{}", phys.logs(), rogue.logs());
    let v: serde_json::Value = serde_json::from_str(&read(&out)).unwrap();
    let ticks = v["ticks"].as_u64().unwrap();
    assert!(ticks > 0);
    assert_eq!(v["rejected_replies"].as_u64(), Some(ticks), "every rogue reply is rejected: {v}");
    assert_eq!(v["deadline_misses"].as_u64(), Some(0));
    // Each kind of bad answer is named in the simulator's log: the cut binary frame by the
    // field it stops at, the bytes that are neither by JSON's error.
    let log = phys.stderr();
    for why in ["number out of range", "5 targets", "expected value", "rogue controller says no", "not a valid lockstep frame for physics.joint_targets: targets"] {
        assert!(log.contains(why), "no rejection saying `{why}`:\n{log}");
    }
    drop(rogue);

    // A controller that answers some ticks after their deadline: each is a miss, and its late
    // answer, when it comes, is dropped, not taken for the tick in progress (which would be
    // rejected as targets for another tick, and shift every tick after it).
    let ep = endpoint(free_port());
    let late = Proc::spawn(&dir, "late", &python, &[script, &ep, "late", "150"]);
    wait_for(Duration::from_secs(30), "the late controller", &[&late], || late.stdout().contains("up").then_some(()));
    let out = dir.join("late.json");
    let out_s = out.display().to_string();
    let mut phys = Proc::biomim(
        &dir,
        "physics-late",
        &["service", "physics", "--from", &from, "--connect", &ep, "--controller", "late", "--seconds", "1", "--deadline-ms", "100", "--out", &out_s],
    );
    assert_eq!(phys.wait(Duration::from_secs(120)), 0, "{}\n{}", phys.logs(), late.logs());
    let v: serde_json::Value = serde_json::from_str(&read(&out)).unwrap();
    let (misses, late_n) = (v["deadline_misses"].as_u64().unwrap(), v["late_replies"].as_u64().unwrap());
    assert!(v["ticks"].as_u64().unwrap() > 15, "{v}");
    assert!(misses >= 1 && late_n >= 1 && late_n <= misses, "misses {misses}, late {late_n}: {v}");
    assert_eq!(v["rejected_replies"].as_u64(), Some(0), "a late answer was taken for a later tick: {v}");
}

/// The committed default walker (`tests/fixtures/default-walker`: the default run's fitted
/// network and step-(vi) genome) walks a 15 s flat trial upright and is set against the gait
/// data: walk.md's table, walk.json's rows and `walk_human.png`, the comparison's positive path
/// through the binary, which the tiny runs above cannot reach (their walkers fall within 2 s);
/// over the bus (three walkers in flight) the report is the in-process one, byte for byte. The
/// hips' shapes are the data's (correlation above 0.9; README: 0.98 and 1.00 over the 60 s walk),
/// the knees' and ankles' not (below 0.5; 0.10 / 0.02 and −0.28 / −0.24).
#[test]
fn the_default_walker_walks_and_is_set_against_the_gait_data_in_process_and_over_the_bus() {
    let dir = temp_dir("walk-default-walker");
    let fixture = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/default-walker/results.json");
    let mut reports = Vec::new();
    for (name, bus) in [("in-process", false), ("over-bus", true)] {
        let run = dir.join(name);
        std::fs::create_dir_all(&run).unwrap();
        std::fs::copy(fixture, run.join("results.json")).unwrap();
        let r = run.display().to_string();
        let mut args = vec!["walk", &r, "--seconds", "15", "--sweep", "2", "--slopes", "0", "--slope-sweep", "0"];
        if bus {
            args.extend(["--over-bus", "--in-flight", "3"]);
        }
        let mut p = Proc::biomim(&dir, name, &args);
        assert_eq!(p.wait(Duration::from_secs(180)), 0, "{}", p.logs());
        let png = std::fs::read(run.join("walk_human.png")).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000, "walk_human.png: {} bytes", png.len());
        reports.push((read(&run.join("walk.json")), read(&run.join("walk.md"))));
    }
    assert_eq!(reports[0], reports[1], "the walking experiment over the bus differs from the in-process one");
    let (json, md) = &reports[0];
    let v: serde_json::Value = serde_json::from_str(json).unwrap();
    let flat = &v["rows"][0];
    assert_eq!((flat["trial"].as_str(), flat["metrics"]["fell"].as_bool()), (Some("flat, feedback"), Some(false)), "{flat}");
    assert!(flat["metrics"]["strides"].as_u64().is_some_and(|n| n >= 10), "{flat}");
    let rows = v["against_gait_data"]["rows"].as_array().unwrap_or_else(|| panic!("no comparison: {}", v["against_gait_data"]));
    let corr = |signal: &str, side: &str| {
        let r = rows.iter().find(|r| r["signal"] == signal && r["side"] == side).unwrap_or_else(|| panic!("no {signal} {side}: {rows:?}"));
        assert!(r["strides"].as_u64().is_some_and(|n| n >= 2), "{r}");
        assert!(r["stance_correlation"].as_f64().is_some_and(f64::is_finite), "{r}");
        let lag = r["lag_pct"].as_f64().unwrap_or_else(|| panic!("no lag: {r}"));
        assert!(lag > -50.0 && lag <= 50.0 && r["lagged_correlation"].as_f64().unwrap() >= r["correlation"].as_f64().unwrap(), "{r}");
        let curve = |k: &str| -> Vec<f64> { serde_json::from_value(r[k].clone()).unwrap_or_else(|e| panic!("{k}: {e}: {r}")) };
        assert_eq!((curve("walk_mean_deg").len(), curve("data_mean_deg").len()), (50, 50), "{r}");
        // The swing peak is the mean cycle's largest value from 60 % on (sample 30), and where.
        let walk = curve("walk_mean_deg");
        let k = (30..50).fold(30, |b, k| if walk[k] > walk[b] { k } else { b });
        assert_eq!((r["swing_peak_deg"].as_f64(), r["swing_peak_pct"].as_f64()), (Some(walk[k]), Some(2.0 * k as f64)), "{r}");
        r["correlation"].as_f64().unwrap()
    };
    for side in ["right", "left"] {
        assert!(corr("hip flexion", side) > 0.9, "{rows:?}");
        assert!(corr("knee flexion", side) < 0.5 && corr("ankle dorsiflexion", side) < 0.5, "{rows:?}");
    }
    assert!(corr("pelvis rotation", "pelvis") > 0.5, "{rows:?}");
    assert_eq!(rows.len(), 7, "hip, knee and ankle of each leg and the pelvis: {rows:?}");
    assert!(md.contains("Against the gait data (the CPG's fit targets: Schwartz et al. 2008, speed Free)") && md.contains("| hip flexion | right |"), "{md}");
}

/// The phase reset reaches the controller over the bus as in process: the committed default
/// walker under `--phase-reset touchdown_knee` walks the same 15 s both ways, byte for byte,
/// and not the walk it walks without the reset (docs/walker.md, "The phase reset": 56.99 m in 60 s
/// with it, 69.98 m without).
#[test]
fn the_phase_reset_walks_alike_in_process_and_over_the_bus() {
    let dir = temp_dir("walk-phase-reset");
    let fixture = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/default-walker/results.json");
    let mut reports = Vec::new();
    for (name, bus, reset) in [("in-process", false, true), ("over-bus", true, true), ("no-reset", false, false)] {
        let run = dir.join(name);
        std::fs::create_dir_all(&run).unwrap();
        std::fs::copy(fixture, run.join("results.json")).unwrap();
        let r = run.display().to_string();
        let mut args = vec!["walk", &r, "--seconds", "15", "--sweep", "2", "--slopes", "0", "--slope-sweep", "0"];
        if reset {
            args.extend(["--phase-reset", "touchdown_knee"]);
        }
        if bus {
            args.extend(["--over-bus", "--in-flight", "3"]);
        }
        let mut p = Proc::biomim(&dir, name, &args);
        assert_eq!(p.wait(Duration::from_secs(180)), 0, "{}", p.logs());
        reports.push((read(&run.join("walk.json")), read(&run.join("walk.md"))));
    }
    assert_eq!(reports[0], reports[1], "the phase reset over the bus differs from the in-process one");
    let flat = |k: usize| -> serde_json::Value { serde_json::from_str::<serde_json::Value>(&reports[k].0).unwrap()["rows"][0]["metrics"].clone() };
    assert_eq!((flat(0)["fell"].as_bool(), flat(2)["fell"].as_bool()), (Some(false), Some(false)), "both walk the 15 s: {} {}", flat(0), flat(2));
    assert_ne!(flat(0)["distance_m"], flat(2)["distance_m"], "the reset changes the walk");
    assert!(reports[0].1.contains("Phase reset: `touchdown_knee` (beyond the paper): at each touchdown") && !reports[2].1.contains("Phase reset"), "{}", reports[0].1);
}

/// The toe-off walker (`tests/fixtures/toe-off-knee-walker`: session 25's step (vi) under
/// `walk.phase_reset = "toe_off_knee"`; docs/walker.md, "The phase reset"): under its own rule its
/// right knee flexes in swing on the data's time (the mean cycle's peak within 62–82 % of the
/// cycle, its swing peak, walk.md's from 60 % on, above 30°, correlation with the data above
/// 0.45; README: 35.9° at 74 %, 0.56 over 60 s), its left knee does not (its swing peak under
/// 30°); without the reset the right knee peaks outside the swing and correlates below 0.3
/// (README: 0.13), as the default walker's.
#[test]
fn the_toe_off_walkers_right_knee_swings_on_time_with_the_reset_and_not_without() {
    let dir = temp_dir("walk-toe-off-knee");
    let fixture = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/toe-off-knee-walker/results.json");
    // The right and the left knee's mean cycles, and the right knee's correlation.
    let walk = |name: &str, extra: &[&str]| {
        let run = dir.join(name);
        std::fs::create_dir_all(&run).unwrap();
        std::fs::copy(fixture, run.join("results.json")).unwrap();
        let r = run.display().to_string();
        let mut args = vec!["walk", &r, "--seconds", "15", "--sweep", "2", "--slopes", "0", "--slope-sweep", "0"];
        args.extend(extra);
        let mut p = Proc::biomim(&dir, name, &args);
        assert_eq!(p.wait(Duration::from_secs(180)), 0, "{}", p.logs());
        let v: serde_json::Value = serde_json::from_str(&read(&run.join("walk.json"))).unwrap();
        assert_eq!(v["rows"][0]["metrics"]["fell"], false, "{}", v["rows"][0]);
        // A knee's mean cycle, its correlation and its swing peak (walk.md's, from 60 % on).
        let knee = |side: &str| -> (Vec<f64>, f64, f64) {
            let rows = v["against_gait_data"]["rows"].as_array().unwrap_or_else(|| panic!("no comparison: {v}"));
            let r = rows.iter().find(|r| r["signal"] == "knee flexion" && r["side"] == side).unwrap();
            (serde_json::from_value(r["walk_mean_deg"].clone()).unwrap(), r["correlation"].as_f64().unwrap(), r["swing_peak_deg"].as_f64().unwrap())
        };
        (knee("right"), knee("left"), read(&run.join("walk.md")))
    };
    // Where a mean cycle (50 samples, 2 % apart) peaks, % of the cycle.
    let peak = |c: &[f64]| 2 * c.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
    let ((right, corr, swing), (left, _, left_swing), md) = walk("reset", &[]);
    assert!(md.contains("Phase reset: `toe_off_knee` (beyond the paper)"), "{md}");
    assert!((62..=82).contains(&peak(&right)) && swing > 30.0 && corr > 0.45, "right knee {right:?}, correlation {corr}, swing peak {swing}");
    assert!(left_swing < 30.0, "the left knee flexes in swing: {left:?}");
    let ((right, corr, _), _, _) = walk("no-reset", &["--phase-reset", "none"]);
    assert!(!(62..=82).contains(&peak(&right)) && corr < 0.3, "without the reset: right knee {right:?}, correlation {corr}");
}

/// `biomim walk RUN --at-rest` prints what the committed default walker's CPG commands without
/// the body, the figures the README quotes and `src/walk_cmd.rs`'s test checks (knees of
/// 17–51° and 17–49°, a rhythm of 0.686 s), and walks nothing; with `--over-bus` it is refused.
#[test]
fn the_cpg_at_rest_is_printed_for_a_run_folder() {
    let dir = temp_dir("walk-at-rest");
    let run = dir.join("run");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::copy(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/default-walker/results.json"), run.join("results.json")).unwrap();
    let r = run.display().to_string();
    let mut p = Proc::biomim(&dir, "at-rest", &["walk", &r, "--at-rest"]);
    assert_eq!(p.wait(Duration::from_secs(60)), 0, "{}", p.logs());
    let out = p.stdout();
    assert!(out.contains("knee_r: 17..51 deg") && out.contains("knee_l: 17..49 deg") && out.contains("right hip: 14 cycles of 0.686 s"), "{out}");
    assert!(out.contains("right knee_flexion: -4 % of the cycle behind the hip"), "{out}");
    assert!(!run.join("walk.md").exists(), "--at-rest walks nothing");
    let mut p = Proc::biomim(&dir, "at-rest-bus", &["walk", &r, "--at-rest", "--over-bus"]);
    assert_eq!(p.wait(Duration::from_secs(60)), 2, "{}", p.logs());
    assert!(p.stderr().contains("--at-rest") && p.stderr().contains("--over-bus"), "{}", p.logs());
}
