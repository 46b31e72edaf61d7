//! Quick walking trials for tuning by hand:
//! `cargo run --release -p biomim-physics --example sweep -- RUN_DIR/results.json SECONDS key=value...`
//! A trial per argument, `key=value` pairs joined by commas; keys: fb (touch feedback on/off),
//! hip, knee, ankle, trunk, posture, prate, pd, pv, torso, lean (the `Feedback` gains), amp,
//! speed, ramp, stiff, tempo, free (3-D), slope, pose (start in the pattern's posture), trace
//! (print every N ticks), multibody (1: multibody joints), iters and sweeps (rapier's solver
//! iterations and Gauss–Seidel sweeps per iteration). The biped defaults to the experiment's
//! (impulse joints, 1 iteration × 8 sweeps, `paper.toml`); the CPG settings are paper.toml's,
//! not the run's.
//! E.g. `... 20 fb=0 fb=0,free=1` plays the fitted pattern back in both modes.
use biomim_cpg::controller::Feedback;
use biomim_physics::walk::{run_trial, TrialConfig};
use biomim_protocol::ga::{EvalSettings, Structure};
use biomim_sim_biped::{BipedConfig, Joints, Mode};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&a[1]).unwrap()).unwrap();
    let params: Vec<f64> = v["summary"]["final_params"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let secs: f64 = a[2].parse().unwrap();
    for spec in &a[3..] {
        let mut fb = Feedback { enabled: true, hip: 0.0, knee: 0.0, ankle: 0.0, trunk: 0.0, posture: 0.0, amplitude: 1.0, ..Feedback::default() };
        let mut slope = 0.0;
        let (mut speed, mut ramp, mut stiff, mut tempo, mut mode, mut trace, mut pose) = (0.0, 1.0, 1.0, 1.0, Mode::Sagittal, 0.0, 0.0);
        // paper.toml's biped: impulse joints, 1 solver iteration of 8 sweeps.
        let (mut joint_kind, mut iters, mut sweeps) = (Joints::Impulse, 1, 8);
        for kv in spec.split(',') {
            let (k, x) = kv.split_once('=').unwrap();
            let x: f64 = x.parse().unwrap();
            match k {
                "fb" => fb.enabled = x != 0.0,
                "hip" => fb.hip = x,
                "knee" => fb.knee = x,
                "ankle" => fb.ankle = x,
                "trunk" => fb.trunk = x,
                "posture" => fb.posture = x,
                "amp" => fb.amplitude = x,
                "prate" => fb.posture_rate = x,
                "pd" => fb.place_d = x,
                "torso" => fb.torso = x,
                "lean" => fb.lean = x,
                "pv" => fb.place_v = x,
                "speed" => speed = x,
                "ramp" => ramp = x,
                "stiff" => stiff = x,
                "tempo" => tempo = x,
                "trace" => trace = x,
                "slope" => slope = x,
                "pose" => pose = x,
                "free" => mode = if x != 0.0 { Mode::Free } else { Mode::Sagittal },
                "multibody" => joint_kind = if x != 0.0 { Joints::Multibody } else { Joints::Impulse },
                "iters" => iters = x as u32,
                "sweeps" => sweeps = x as u32,
                _ => panic!("unknown key {k}"),
            }
        }
        let settings = EvalSettings { dt_s: 0.01, transient_s: 3.0, cycles: 2, u0: 1.0, tau_min_s: 0.02 * tempo, tau_scale_s: 0.2 * tempo };
        let structure = Structure::PAPER;
        let mut biped = BipedConfig { mode, initial_speed: speed, slope_deg: slope, joint_kind, solver_iterations: iters, pgs_iterations: sweeps, ..BipedConfig::default() };
        for j in biped.joints.iter_mut() {
            j.k *= stiff;
            j.c *= stiff;
        }
        if pose != 0.0 {
            biped.initial_angles = biomim_physics::walk::pattern_posture(&params, &structure, &settings, fb, 3.0).unwrap();
        }
        let cfg = TrialConfig { duration_s: secs, warm_up_s: 3.0, ramp_s: ramp, biped, feedback: fb, push: None };
        let m = run_trial(&params, &structure, &settings, &cfg, "sweep", |st, t| {
            if trace > 0.0 && st.tick % (trace as u64) == 0 {
                let s = biomim_physics::walk::sensors(st, false);
                let d = |v: &[f64]| v.iter().map(|x| format!("{:5.2}", x)).collect::<Vec<_>>().join(" ");
                println!(
                    "t={:5.2} x={:5.2} y={:4.2} tilt={:5.2} pitch={:5.2} load={:4.2},{:4.2} ang[{}] tgt[{}]",
                    st.time_s,
                    st.pelvis_pos[0],
                    st.pelvis_pos[1],
                    st.trunk_tilt,
                    s.trunk_pitch,
                    s.load[0],
                    s.load[1],
                    d(&st.angles[..7]),
                    d(&t.targets[..7])
                );
            }
        })
        .unwrap();
        println!(
            "{spec:<60} fell={} t={:5.2} d={:5.2} v={:4.2} strides={:2} T={:.2} L={:.2}",
            m.fell as u8, m.time_s, m.distance_m, m.mean_speed_m_s, m.strides, m.stride_period_s, m.stride_length_m
        );
    }
}
