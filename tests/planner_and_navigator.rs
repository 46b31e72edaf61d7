//! The TOPS planner and the SOM navigator as services (issues 4 and 5): queried by third-party
//! clients (zenoh-cli, eclipse-zenoh), in lockstep across processes, and fed bad input.

mod common;
use biomim_protocol::tops::{PlanRequest, TaskSpec, TrajectoryModel};
use common::*;
use std::time::Duration;

#[test]
fn tops_planner_answers_zenoh_cli_and_rejects_bad_tasks() {
    let dir = temp_dir("tops");
    let ep = endpoint(free_port());
    let mut planner = Proc::biomim(&dir, "planner", &["service", "tops-planner", "--listen", &ep, "--instance", "tops"]);
    wait_for(Duration::from_secs(30), "the planner", &[&planner], || planner.stderr().contains("tops-planner tops up").then_some(()));
    let req = PlanRequest { request_id: "cli-1".into(), task: TaskSpec::paper(), model: TrajectoryModel::MinimumJerk, alpha: 5.0, monte_carlo_rollouts: 200, seed: 3 };
    let body = String::from_utf8(biomim_protocol::encode(&req)).unwrap();
    let zenoh = venv_bin("zenoh");
    let mut cli = Proc::spawn(&dir, "zenoh-get", &zenoh, &["--connect", &ep, "get", "-s", "biomim/tops-planner/tops/plan", "-v", &body, "--encoder", "text", "--decoder", "json"]);
    assert_eq!(cli.wait(Duration::from_secs(120)), 0, "{}\n{}", cli.logs(), planner.logs());
    let out = cli.stdout();
    let line = out.lines().find(|l| l.contains("tops.plan_reply")).unwrap_or_else(|| panic!("no plan reply:\n{}\n{}", cli.logs(), planner.logs()));
    let v: serde_json::Value = serde_json::from_str(line).expect("reply is JSON");
    assert_eq!(v["body"]["request_id"], "cli-1");
    // MJ on this task (NOTES.md): path/chord 1.284 and a dip of 92.3 mm, on the side opposite
    // the target's motion.
    fn find<'a>(v: &'a serde_json::Value, k: &str) -> Option<&'a serde_json::Value> {
        match v {
            serde_json::Value::Object(m) => m.get(k).or_else(|| m.values().find_map(|x| find(x, k))),
            serde_json::Value::Array(a) => a.iter().find_map(|x| find(x, k)),
            _ => None,
        }
    }
    let dev = find(&v, "signed_deviation_m").and_then(|x| x.as_f64()).expect("signed_deviation_m");
    let ratio = find(&v, "path_over_chord").and_then(|x| x.as_f64()).expect("path_over_chord");
    assert!((dev + 0.0923).abs() < 5e-4, "MJ deviation {dev}");
    assert!((ratio - 1.284).abs() < 1e-3, "MJ path/chord {ratio}");

    // An infeasible task: the target appears after the movement ends.
    let mut bad = req.clone();
    bad.task.timing.t_f_s = bad.task.timing.t_e_s + 0.1;
    let body = String::from_utf8(biomim_protocol::encode(&bad)).unwrap();
    let mut cli =
        Proc::spawn(&dir, "zenoh-get-bad", &zenoh, &["--connect", &ep, "get", "-s", "biomim/tops-planner/tops/plan", "-v", &body, "--encoder", "text", "--decoder", "json"]);
    cli.wait(Duration::from_secs(60));
    let all = cli.stdout() + &cli.stderr();
    assert!(all.contains("t_f"), "the error reply should name the field:\n{all}");
    // Garbage, and the service goes on.
    let mut cli = Proc::spawn(&dir, "zenoh-get-garbage", &zenoh, &["--connect", &ep, "get", "-s", "biomim/tops-planner/tops/plan", "-v", "{not json", "--encoder", "text"]);
    cli.wait(Duration::from_secs(60));
    let mut st = Proc::biomim(&dir, "status", &["status", "--connect", &ep, "--json"]);
    assert_eq!(st.wait(Duration::from_secs(30)), 0, "{}", st.logs());
    let v: serde_json::Value = serde_json::from_str(&st.stdout()).expect("status json");
    let tops = v.as_array().unwrap().iter().find(|s| s["service"] == "tops-planner").expect("planner status").clone();
    assert_eq!(tops["handled"], 1, "{tops}");
    assert!(tops["rejected"].as_u64().unwrap() >= 2, "{tops}");
    assert!(planner.is_running());
}

#[test]
fn sonar_world_and_navigator_walk_alike_across_processes_and_reject_bad_readings() {
    let dir = temp_dir("navigation");
    let nav_dir = dir.join("nav");
    let nd = nav_dir.display().to_string();
    let mut p = Proc::biomim(&dir, "navigate", &["navigate", "--out", &nd, "--steps", "300", "--trials", "1"]);
    assert_eq!(p.wait(Duration::from_secs(300)), 0, "{}", p.logs());
    assert!(p.stdout().contains("collisions"), "{}", p.stdout());
    for f in ["sor_map.json", "report.md", "teaching.csv", "fig2_heading_map.png", "navigation.rrd"] {
        assert!(nav_dir.join(f).exists(), "navigate wrote no {f}");
    }
    let rrd = nav_dir.join("navigation.rrd").display().to_string();
    let mut verify = Proc::spawn(&dir, "verify-nav", &venv_bin("rerun"), &["rrd", "verify", &rrd]);
    assert_eq!(verify.wait(Duration::from_secs(120)), 0, "{}", verify.logs());
    // The replay ran over the bus (a navigator and a sonar world service in this process) and
    // the recorder got every message: 2 per step, 2,000 steps, 3 test maps and the pool.
    assert!(p.stderr().contains("replay over the bus, pool: 2000 steps"), "{}", p.logs());
    assert!(p.stderr().contains("navigation recording: 16000 messages from the bus"), "{}", p.logs());
    // The replay: map, robot, rays, path, the SOM panels and the winner, per test map and the pool.
    let entities = rrd_entities(&dir, &rrd);
    for run in ["replay-test_office", "replay-test_zigzag", "replay-test_pillars", "replay-pool"] {
        for e in ["map/image", "map/robot", "map/sonar", "map/path", "som/heading", "som/u_matrix", "som/winner", "ranges/forward", "command/tx"] {
            let want = format!("navigation/{run}/{e}");
            assert!(entities.contains(&want), "navigation.rrd has no {want}: {entities:?}");
        }
    }
    assert!(entities.iter().any(|e| e == "navigation/figures/fig2_heading_map"), "{entities:?}");
    let map = nav_dir.join("sor_map.json").display().to_string();

    // One process (world and navigator over the bus), the pure loop, and two processes.
    let (one, reference) = (dir.join("one.json"), dir.join("ref.json"));
    let (one_s, ref_s, ep1) = (one.display().to_string(), reference.display().to_string(), endpoint(free_port()));
    let mut w = Proc::biomim(
        &dir,
        "world-one",
        &["service", "sonar-world", "--listen", &ep1, "--local-map", &map, "--world", "test_zigzag", "--steps", "400", "--out", &one_s, "--reference-out", &ref_s],
    );
    assert_eq!(w.wait(Duration::from_secs(120)), 0, "{}", w.logs());
    let ep2 = endpoint(free_port());
    let nav = Proc::biomim(&dir, "navigator", &["service", "som-navigator", "--map", &map, "--listen", &ep2, "--instance", "nav-a"]);
    // The dashboard service records the robot, its sonar rays and path from the bus.
    let rrd = dir.join("sonar.rrd");
    let rrd_s = rrd.display().to_string();
    let mut dash = Proc::biomim(&dir, "dashboard", &["service", "dashboard", "--connect", &ep2, "--rerun", "save", &rrd_s]);
    wait_for(Duration::from_secs(30), "the dashboard", &[&dash], || dash.stderr().contains("service up").then_some(()));
    std::thread::sleep(Duration::from_millis(500));
    let two = dir.join("two.json");
    let two_s = two.display().to_string();
    let mut w =
        Proc::biomim(&dir, "world-two", &["service", "sonar-world", "--connect", &ep2, "--navigator", "nav-a", "--world", "test_zigzag", "--steps", "400", "--out", &two_s]);
    assert_eq!(w.wait(Duration::from_secs(120)), 0, "{}\n{}", w.logs(), nav.logs());
    let traj = |p: &std::path::Path| -> serde_json::Value { serde_json::from_str::<serde_json::Value>(&read(p)).unwrap()["trajectory"].clone() };
    assert_eq!(traj(&reference).as_array().map(|a| a.len()), Some(400));
    assert_eq!(traj(&reference), traj(&one), "one process differs from the pure loop");
    assert_eq!(traj(&reference), traj(&two), "two processes differ from the pure loop");
    dash.signal(2);
    assert_eq!(dash.wait(Duration::from_secs(30)), 0, "{}", dash.logs());
    let size = std::fs::metadata(&rrd).map(|m| m.len()).unwrap_or(0);
    assert!(size > 10_000, "sonar recording is {size} bytes\n{}", dash.logs());
    let mut verify = Proc::spawn(&dir, "verify-sonar", &venv_bin("rerun"), &["rrd", "verify", &rrd_s]);
    assert_eq!(verify.wait(Duration::from_secs(120)), 0, "{}", verify.logs());
    // The live view from the bus: the world's map (asked of its `map` queryable), the robot on
    // it, and the navigator's SOM (its `som` queryable) with the winner of every reply.
    let entities = rrd_entities(&dir, &rrd_s);
    for e in ["map/image", "map/robot", "map/sonar", "map/path", "som/heading", "som/u_matrix", "som/winner", "ranges/forward", "command/ty"] {
        let want = format!("navigation/sonar-1/{e}");
        assert!(entities.contains(&want), "the live recording has no {want}: {entities:?}\n{}", dash.logs());
    }

    // A reading with five ranges, from eclipse-zenoh: an error reply, counted; the navigator goes on.
    let python = venv_bin("python");
    let script = format!(
        "import zenoh, json\nc = zenoh.Config()\nc.insert_json5('mode', '\"peer\"')\nc.insert_json5('connect/endpoints', json.dumps(['{ep2}']))\nc.insert_json5('scouting/multicast/enabled', 'false')\ns = zenoh.open(c)\nmsg = json.dumps({{'schema': 1, 'kind': 'som.sonar_reading', 'body': {{'run_id': 'py', 'tick': 0, 'ranges_m': [1, 1, 1, 1, 1]}}}})\nfor r in s.get('biomim/som-navigator/nav-a/step', payload=msg, timeout=10.0):\n    print('OK' if r.ok is not None else 'ERR ' + r.err.payload.to_bytes().decode())\ns.close()\n"
    );
    let mut py = Proc::spawn(&dir, "five-ranges", &python, &["-c", &script]);
    assert_eq!(py.wait(Duration::from_secs(60)), 0, "{}", py.logs());
    assert!(py.stdout().contains("ERR") && py.stdout().contains("5 ranges"), "{}", py.stdout());
    // The navigator's SOM, as a third-party client reads it: 40 × 40 nodes, a heading each.
    let script = format!(
        "import zenoh, json\nc = zenoh.Config()\nc.insert_json5('mode', '\"peer\"')\nc.insert_json5('connect/endpoints', json.dumps(['{ep2}']))\nc.insert_json5('scouting/multicast/enabled', 'false')\ns = zenoh.open(c)\nfor r in s.get('biomim/som-navigator/nav-a/som', timeout=10.0):\n    b = json.loads(r.ok.payload.to_bytes())['body']\n    print('SOM', b['cols'], b['rows'], len(b['headings']), len(b['u_matrix']))\ns.close()\n"
    );
    let mut py = Proc::spawn(&dir, "som-view", &python, &["-c", &script]);
    assert_eq!(py.wait(Duration::from_secs(60)), 0, "{}", py.logs());
    assert!(py.stdout().contains("SOM 40 40 1600 1600"), "{}", py.stdout());
    let mut st = Proc::biomim(&dir, "status", &["status", "--connect", &ep2, "--json"]);
    assert_eq!(st.wait(Duration::from_secs(30)), 0, "{}", st.logs());
    let v: serde_json::Value = serde_json::from_str(&st.stdout()).expect("status json");
    let n = v.as_array().unwrap().iter().find(|s| s["service"] == "som-navigator").expect("navigator status").clone();
    assert_eq!(n["rejected"], 1, "{n}");
    assert_eq!(n["handled"], 400, "{n}");
    drop(nav);

    // A world from a user's map file (ROS map_server YAML + PGM), one process.
    let user = dir.join("user_map.yaml");
    biomim_sim_sonar::builtin::by_name("test_pillars").unwrap().write_ros(&user).unwrap();
    let user_s = user.display().to_string();
    let mut w = Proc::biomim(&dir, "world-file", &["service", "sonar-world", "--listen", &endpoint(free_port()), "--local-map", &map, "--world", &user_s, "--steps", "200"]);
    assert_eq!(w.wait(Duration::from_secs(120)), 0, "{}", w.logs());
    assert!(w.stdout().contains("200 steps"), "{}", w.logs());
    // A missing map file and an unknown world name: clear errors naming them.
    let mut w = Proc::biomim(&dir, "world-missing", &["service", "sonar-world", "--world", "/nonexistent/map.yaml", "--local-map", &map]);
    assert_eq!(w.wait(Duration::from_secs(30)), 1);
    assert!(w.stderr().contains("/nonexistent/map.yaml"), "{}", w.logs());
    let mut w = Proc::biomim(&dir, "world-unknown", &["service", "sonar-world", "--world", "test_ofice", "--local-map", &map]);
    assert_eq!(w.wait(Duration::from_secs(30)), 1);
    assert!(w.stderr().contains("test_ofice") && w.stderr().contains("test_office"), "{}", w.logs());

    // A corrupt map file: a clear error naming it.
    let bad = dir.join("bad_map.json");
    std::fs::write(&bad, "{\"format\": \"something else\"}").unwrap();
    let bad_s = bad.display().to_string();
    let mut p = Proc::biomim(&dir, "bad-map", &["service", "som-navigator", "--map", &bad_s]);
    assert_eq!(p.wait(Duration::from_secs(30)), 1);
    assert!(p.stderr().contains("bad_map.json"), "{}", p.logs());
}

#[test]
fn plan_writes_the_table_fig6_and_a_valid_recording() {
    let dir = temp_dir("plan");
    let out = dir.join("tops");
    let o = out.display().to_string();
    let mut p = Proc::biomim(&dir, "plan", &["plan", "--out", &o, "--rollouts", "2000"]);
    assert_eq!(p.wait(Duration::from_secs(300)), 0, "{}", p.logs());
    let md = read(&out.join("tops.md"));
    assert!(md.contains("Does the paper's claim reproduce?"), "{md}");
    for m in ["MJ", "MTC", "MCTC", "MV", "TOPS(0)", "TOPS(5)"] {
        assert!(md.contains(m), "tops.md lacks {m}");
    }
    for f in ["fig6_paths.png", "fig6_speeds.png", "tops.json", "tops.rrd"] {
        assert!(out.join(f).exists(), "plan wrote no {f}");
    }
    let rrd = out.join("tops.rrd").display().to_string();
    let mut verify = Proc::spawn(&dir, "verify-tops", &venv_bin("rerun"), &["rrd", "verify", &rrd]);
    assert_eq!(verify.wait(Duration::from_secs(120)), 0, "{}", verify.logs());
}
