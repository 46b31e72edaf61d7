//! The run report on a small synthetic run: files, PNG sizes, and the Markdown's tables.

use biomim_dashboards::report::{fit_figure_size, write_report, ReportInput, CONVERGENCE_SIZE};
use biomim_protocol::ga::{JointFit, LegLinks, RunSummary, Stats, StepId, StepSummary, Structure};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// A fresh directory per test, so parallel tests and reruns never see each other's files.
fn temp_dir(name: &str) -> PathBuf {
    let nanos = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    let dir = std::env::temp_dir().join(format!("biomim-report-{name}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

const N: usize = 20;

/// A joint whose CPG output is the target shifted by `offset_deg`, so its RMS is `offset_deg`.
fn joint(name: &str, amplitude: f64, sd: f64, offset_deg: f64) -> JointFit {
    let target: Vec<f64> = (0..N).map(|k| amplitude * (2.0 * std::f64::consts::PI * k as f64 / N as f64).sin()).collect();
    JointFit { joint: name.into(), output_deg: target.iter().map(|t| t + offset_deg).collect(), target_deg: target, sd_deg: vec![sd; N], rms_deg: offset_deg, mean_sd_deg: sd }
}

fn step(index: u32, label: &str, leg_links: LegLinks, best_error: f64, fit: Vec<JointFit>) -> StepSummary {
    let logbook: Vec<Stats> = (0..5)
        .map(|g| {
            let min = best_error * (1.0 + 1.0 / (g as f64 + 1.0));
            // The first generation's mean is above the worst score, to exercise the clamp.
            let mean = if g == 0 { 5000.0 } else { 3.0 * min };
            Stats { min, mean, max: 1000.0, std: 1.0 }
        })
        .collect();
    StepSummary {
        run_id: "test-run".into(),
        step_index: index,
        step: StepId::OneLeg,
        label: label.into(),
        structure: Structure { self_recurrent: false, leg_links, symmetric_legs: false },
        generations: 5,
        best_error,
        best_genome: "abc0".into(),
        best_params: vec![0.1, 0.2],
        best_fit: fit,
        logbook,
        hall_of_fame: vec![best_error],
        pick: None,
        seed_error: None,
        elapsed_s: 1.5,
    }
}

fn summary(steps: &[StepSummary]) -> RunSummary {
    RunSummary {
        run_id: "test-run".into(),
        seed: 7,
        steps: steps.iter().map(|s| s.label.clone()).collect(),
        final_error: steps.last().map_or(0.0, |s| s.best_error),
        final_params: vec![0.1, 0.2],
        evaluations: 1200,
        elapsed_s: 3.0,
    }
}

fn input<'a>(steps: &'a [StepSummary], summary: &'a RunSummary, workers: &'a [String]) -> ReportInput<'a> {
    ReportInput {
        title: "biomim run test-run",
        run_id: "test-run",
        command: "biomim fit --config experiments/paper.toml",
        config_toml: "[ga]\ngenerations = 5\n",
        steps,
        summary,
        workers,
    }
}

/// Width and height from the IHDR chunk, which the PNG format requires to come first.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    assert!(bytes.len() > 24, "{} is too short for a PNG", path.display());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} lacks the PNG signature", path.display());
    assert_eq!(&bytes[12..16], b"IHDR", "{}: first chunk is not IHDR", path.display());
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

#[test]
fn writes_figures_and_markdown() {
    let joints = || vec![joint("hip_r", 25.0, 5.0, 3.0), joint("knee_r", 30.0, 6.0, 4.5), joint("ankle_r", 10.0, 4.0, 6.0)];
    let steps = vec![step(0, "ii-bi", LegLinks::Bidirectional, 1.25, joints()), step(1, "ii", LegLinks::Unidirectional, 0.75, joints())];
    let summary = summary(&steps);
    let workers = vec!["worker-a".to_owned(), "worker-b".to_owned()];
    let dir = temp_dir("full");

    let files = write_report(&dir, &input(&steps, &summary, &workers)).expect("write_report");

    let expected = ["convergence.png", "fit_ii-bi.png", "fit_ii.png", "report.md"].map(|f| dir.join(f));
    for f in &expected {
        assert!(f.is_file(), "{} was not written", f.display());
        assert!(files.contains(f), "{} missing from the returned list {files:?}", f.display());
    }
    assert_eq!(files.len(), expected.len(), "{files:?}");

    assert_eq!(png_size(&dir.join("convergence.png")), CONVERGENCE_SIZE);
    assert_eq!(fit_figure_size(3), (1200, 340), "three joints: one row of three panels");
    for f in ["fit_ii-bi.png", "fit_ii.png"] {
        assert_eq!(png_size(&dir.join(f)), fit_figure_size(3), "{f}");
    }

    let md = std::fs::read_to_string(dir.join("report.md")).expect("read report.md");
    for needle in [
        "# biomim run test-run",
        "biomim fit --config experiments/paper.toml",
        "| ii-bi | ii | no | bidirectional | 5 | 1.2500 | 1.5 |",
        "| ii | ii | no | unidirectional | 5 | 0.7500 | 1.5 |",
        "bidirectional (`ii-bi`) best error 1.2500, unidirectional (`ii`) best error 0.7500; \
         lower: unidirectional",
        "| hip_r | 3.00 | 5.00 | 0.60 | yes |",
        "| knee_r | 4.50 | 6.00 | 0.75 | yes |",
        "| ankle_r | 6.00 | 4.00 | 1.50 | no |",
        "2 of 3 joints are within their between-subject SD",
        "not met",
        "](convergence.png)",
        "](fit_ii-bi.png)",
        "](fit_ii.png)",
        "Evaluations per second: 400.0",
        "`worker-a`, `worker-b`",
        "<details>",
        "generations = 5",
    ] {
        assert!(md.contains(needle), "report.md lacks {needle:?}:\n{md}");
    }
    // Step (i) was not part of this run, so no step (i) comparison may be claimed.
    assert!(!md.contains("self-recurrent connections:"), "{md}");

    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn empty_inputs_write_what_they_can() {
    let summary = summary(&[]);
    let dir = temp_dir("empty");
    let files = write_report(&dir, &input(&[], &summary, &[])).expect("write_report with no steps");
    assert_eq!(files, vec![dir.join("report.md")]);
    let md = std::fs::read_to_string(dir.join("report.md")).expect("read report.md");
    assert!(md.contains("No staged step finished."), "{md}");
    assert!(md.contains("Evaluations per second: 400.0"), "{md}");

    // A step with neither a logbook nor a fit: still only the Markdown.
    let mut bare = step(0, "v", LegLinks::Unidirectional, 2.0, Vec::new());
    bare.logbook.clear();
    let steps = [bare];
    let files = write_report(&dir, &input(&steps, &summary, &[])).expect("write_report, bare step");
    assert_eq!(files, vec![dir.join("report.md")]);
    let md = std::fs::read_to_string(dir.join("report.md")).expect("read report.md");
    assert!(md.contains("The final step reported no per-joint fit."), "{md}");
    assert!(md.contains("no convergence plot"), "{md}");

    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn step_i_comparison_is_matched_on_structure() {
    let mut with = step(0, "i-self", LegLinks::Unidirectional, 0.9, Vec::new());
    let mut without = step(1, "i", LegLinks::Unidirectional, 1.1, Vec::new());
    for (s, self_recurrent) in [(&mut with, true), (&mut without, false)] {
        s.step = StepId::Hips;
        s.structure.self_recurrent = self_recurrent;
    }
    let steps = [with, without];
    let summary = summary(&steps);
    let dir = temp_dir("step-i");
    write_report(&dir, &input(&steps, &summary, &[])).expect("write_report");
    let md = std::fs::read_to_string(dir.join("report.md")).expect("read report.md");
    assert!(
        md.contains(
            "self-recurrent connections: with (`i-self`) best error 0.9000, \
             without (`i`) best error 1.1000; lower: with, by 0.2000."
        ),
        "{md}"
    );
    assert!(!md.contains("hip–knee–ankle links"), "{md}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A run whose step (v) held the legs mirrored says so under the staged table; one whose did
/// not (the paper's) does not.
#[test]
fn a_mirrored_step_v_is_named_in_the_report() {
    let mut v = step(0, "v", LegLinks::Unidirectional, 0.9, Vec::new());
    v.step = StepId::Whole;
    for (symmetric, dir) in [(true, "mirrored"), (false, "free")] {
        v.structure.symmetric_legs = symmetric;
        let steps = [v.clone()];
        let summary = summary(&steps);
        let dir = temp_dir(dir);
        write_report(&dir, &input(&steps, &summary, &[])).expect("write_report");
        let md = std::fs::read_to_string(dir.join("report.md")).expect("read report.md");
        assert_eq!(md.contains("Step (v) held the legs mirrored (`cpg.symmetric_legs`"), symmetric, "{md}");
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// A step (vi) that started from a seed genome gives that genome's first-generation error and
/// its credit under the staged table (so that a seed that does not walk on this network shows);
/// one without a seed says nothing of it.
#[test]
fn a_seeded_step_vi_gives_its_seed_genomes_first_error() {
    let mut vi = step(0, "vi", LegLinks::Unidirectional, 0.0089, Vec::new());
    vi.step = StepId::Walk;
    for (seed_error, dir) in [(Some(0.2), "seeded"), (None, "unseeded")] {
        vi.seed_error = seed_error;
        let steps = [vi.clone()];
        let summary = summary(&steps);
        let dir = temp_dir(dir);
        write_report(&dir, &input(&steps, &summary, &[])).expect("write_report");
        let md = std::fs::read_to_string(dir.join("report.md")).expect("read report.md");
        let line = "Step (vi) started from `walk.seed_genome`: its error in generation 0 on this run's network was 0.2000 (a mean credit of 4.0 a trial";
        assert_eq!(md.contains(line), seed_error.is_some(), "{md}");
        if seed_error.is_some() {
            assert!(md.contains("the step's walker's 0.0089 (111.4)"), "{md}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
