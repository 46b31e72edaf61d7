//! Run folders: `runs/<UTC time>-<name>/` with the config, checkpoints, `results.json`,
//! `report.md` and figures, and `run.rrd` (ARCHITECTURE.md, "Runs").

use anyhow::{anyhow, Result};
use biomim_ga::engine::Checkpoint;
use biomim_ga::service::FitOutcome;
use std::path::{Path, PathBuf};

/// Which experiments `biomim run` runs after the fit (`--no-walk`, `--no-navigate`, `--no-plan`),
/// kept in the run folder as `after_fit.json` so that `--resume` does what the run was started
/// to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AfterFit {
    pub walk: bool,
    pub navigate: bool,
    pub plan: bool,
}

impl AfterFit {
    /// Both choices' experiments: what each of them runs.
    pub fn and(self, o: AfterFit) -> AfterFit {
        AfterFit { walk: self.walk && o.walk, navigate: self.navigate && o.navigate, plan: self.plan && o.plan }
    }

    /// "the walking and TOPS experiments run (navigation skipped)", for the log.
    pub fn describe(&self) -> String {
        let names = [(self.walk, "walking"), (self.navigate, "navigation"), (self.plan, "TOPS")];
        let list = |on: bool| {
            let n: Vec<&str> = names.iter().filter(|n| n.0 == on).map(|n| n.1).collect();
            match n.split_last() {
                Some((last, rest)) if !rest.is_empty() => format!("{} and {last}", rest.join(", ")),
                _ => n.join(""),
            }
        };
        match (list(true), list(false)) {
            (run, skip) if skip.is_empty() => format!("the {run} experiments run"),
            (run, skip) if run.is_empty() => format!("no experiment runs ({skip} skipped)"),
            (run, skip) => format!("the {run} experiments run ({skip} skipped)"),
        }
    }
}

const AFTER_FIT: &str = "after_fit.json";

pub struct RunDir {
    pub path: PathBuf,
    /// The folder name; also the run id in every key and message.
    pub id: String,
}

impl RunDir {
    pub fn create(runs_dir: &Path, name: &str) -> Result<Self> {
        let id = format!("{}-{name}", utc_stamp());
        let mut path = runs_dir.join(&id);
        let mut id = id;
        // Two runs started in the same second get distinct folders.
        let mut k = 1;
        while path.exists() {
            k += 1;
            id = format!("{}-{name}-{k}", utc_stamp());
            path = runs_dir.join(&id);
        }
        Self::create_at(&path).map(|mut r| {
            r.id = id;
            r
        })
    }

    pub fn create_at(path: &Path) -> Result<Self> {
        if path.join("checkpoint.json").exists() {
            return Err(anyhow!("{} already holds a run: resume it with --resume, or choose another folder", path.display()));
        }
        std::fs::create_dir_all(path).map_err(|e| anyhow!("create run folder {}: {e}", path.display()))?;
        let id = folder_id(path)?;
        Ok(Self { path: path.to_path_buf(), id })
    }

    pub fn open(path: &Path) -> Result<Self> {
        if !path.join("checkpoint.json").is_file() {
            return Err(anyhow!("{} has no checkpoint.json to resume from", path.display()));
        }
        Ok(Self { path: path.to_path_buf(), id: folder_id(path)? })
    }

    pub fn rrd_path(&self) -> PathBuf {
        // A resumed run keeps the first recording and adds another.
        let first = self.path.join("run.rrd");
        if !first.exists() {
            return first;
        }
        (2..).map(|k| self.path.join(format!("run-{k}.rrd"))).find(|p| !p.exists()).unwrap_or(first)
    }

    pub fn write_config_text(&self, text: &str) -> Result<()> {
        let p = self.path.join("config.toml");
        std::fs::write(&p, text).map_err(|e| anyhow!("write {}: {e}", p.display()))
    }

    pub fn read_config_text(&self) -> Result<String> {
        let p = self.path.join("config.toml");
        std::fs::read_to_string(&p).map_err(|e| anyhow!("read {}: {e}", p.display()))
    }

    pub fn write_after_fit(&self, a: &AfterFit) -> Result<()> {
        biomim_ga::service::write_json_atomic(&self.path.join(AFTER_FIT), a)
    }

    /// `None` for a folder without `after_fit.json` (runs started before session 11).
    pub fn read_after_fit(&self) -> Result<Option<AfterFit>> {
        let p = self.path.join(AFTER_FIT);
        match std::fs::read(&p) {
            Ok(bytes) => serde_json::from_slice(&bytes)
                .map(Some)
                .map_err(|e| anyhow!("{}: not a list of the experiments after the fit ({{\"walk\": bool, \"navigate\": bool, \"plan\": bool}}): {e}", p.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(anyhow!("read {}: {e}", p.display())),
        }
    }

    pub fn read_checkpoint(&self) -> Result<Checkpoint> {
        let p = self.path.join("checkpoint.json");
        let bytes = std::fs::read(&p).map_err(|e| anyhow!("read {}: {e}", p.display()))?;
        serde_json::from_slice(&bytes).map_err(|e| anyhow!("{}: not a biomim checkpoint: {e}", p.display()))
    }

    pub fn write_results(&self, o: &FitOutcome, config_text: &str, command: &str) -> Result<()> {
        let v = serde_json::json!({
            "run_id": self.id,
            "command": command,
            "config_toml": config_text,
            "summary": o.summary,
            "steps": o.steps,
            "workers": o.workers,
            "parameter_names": biomim_cpg::biped::slot_names(),
        });
        biomim_ga::service::write_json_atomic(&self.path.join("results.json"), &v)
    }
}

/// The newest run folder (by name: names start with the UTC time) that has results.json.
pub fn newest_with_results(runs_dir: &Path) -> Result<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(runs_dir)
        .map_err(|e| anyhow!("read {}: {e} (run the GA first: biomim run)", runs_dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("results.json").is_file())
        .collect();
    dirs.sort();
    dirs.pop().ok_or_else(|| anyhow!("no run with results.json in {}: run the GA first (biomim run)", runs_dir.display()))
}

fn folder_id(path: &Path) -> Result<String> {
    let id = path.file_name().and_then(|n| n.to_str()).ok_or_else(|| anyhow!("run folder {} has no usable name", path.display()))?.to_string();
    biomim_protocol::check_id("run folder name", &id).map_err(|e| anyhow!(e))?;
    Ok(id)
}

/// `YYYYMMDDTHHMMSSZ` for now, in UTC (Howard Hinnant's civil-from-days).
pub fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs() as i64).unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// The text `biomim run` prints at the end.
pub fn summary_text(o: &FitOutcome) -> String {
    let mut s = String::new();
    s.push_str(&format!("{:<8} {:>5} {:>12} {:>10}\n", "step", "gens", "best error", "time s"));
    for st in &o.steps {
        s.push_str(&format!("{:<8} {:>5} {:>12.4} {:>10.1}\n", st.label, st.generations, st.best_error, st.elapsed_s));
    }
    if let Some(last) = o.steps.iter().rev().find(|s| !s.best_fit.is_empty()) {
        s.push_str(&format!("\nstep {}: per-joint RMS error against the data's between-subject SD\n", last.label));
        s.push_str(&format!("{:<16} {:>9} {:>9} {:>7}\n", "joint", "RMS deg", "SD deg", "within"));
        let mut within = 0;
        for f in &last.best_fit {
            let ok = f.rms_deg <= f.mean_sd_deg;
            within += usize::from(ok);
            s.push_str(&format!("{:<16} {:>9.2} {:>9.2} {:>7}\n", f.joint, f.rms_deg, f.mean_sd_deg, if ok { "yes" } else { "no" }));
        }
        s.push_str(&format!("{within} of {} joints within one SD\n", last.best_fit.len()));
    }
    s.push_str(&format!(
        "\n{} evaluations in {:.1} s ({:.0}/s); final error {:.4}",
        o.summary.evaluations,
        o.summary.elapsed_s,
        o.summary.evaluations as f64 / o.summary.elapsed_s.max(1e-9),
        o.summary.final_error
    ));
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn stamp_shape() {
        let s = super::utc_stamp();
        assert_eq!(s.len(), 16);
        assert!(s.starts_with("20") && s.ends_with('Z') && s.as_bytes()[8] == b'T');
    }

    #[test]
    fn after_fit_round_trips_and_a_resume_only_skips_more() {
        use super::{AfterFit, RunDir};
        let dir = std::env::temp_dir().join(format!("biomim-after-fit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let run = RunDir::create_at(&dir).unwrap();
        assert_eq!(run.read_after_fit().unwrap(), None, "a folder without after_fit.json");
        let started = AfterFit { walk: true, navigate: false, plan: true };
        run.write_after_fit(&started).unwrap();
        assert_eq!(run.read_after_fit().unwrap(), Some(started));
        let all = AfterFit { walk: true, navigate: true, plan: true };
        assert_eq!(started.and(all), started);
        assert_eq!(started.and(AfterFit { walk: false, ..all }), AfterFit { walk: false, navigate: false, plan: true });
        assert_eq!(started.describe(), "the walking and TOPS experiments run (navigation skipped)");
        assert_eq!(all.describe(), "the walking, navigation and TOPS experiments run");
        assert_eq!(AfterFit { walk: false, navigate: false, plan: false }.describe(), "no experiment runs (walking, navigation and TOPS skipped)");
        // A damaged file is an error that names it, not a silent default.
        std::fs::write(dir.join("after_fit.json"), b"{\"walk\": 1}").unwrap();
        let e = run.read_after_fit().unwrap_err().to_string();
        assert!(e.contains("after_fit.json") && e.contains("walk"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
