//! Test helpers: spawn the real `biomim` binary (and third-party clients), with logs in a temp
//! folder that is printed on failure, timeouts on every wait, and cleanup on drop.
#![allow(dead_code)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub const BIN: &str = env!("CARGO_BIN_EXE_biomim");

/// A temp folder unique to the test.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("biomim-test-{name}-{}-{}", std::process::id(), nanos()));
    std::fs::create_dir_all(&d).expect("create temp dir");
    d
}

fn nanos() -> u128 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0)
}

/// A free loopback TCP port (bound, then released).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0");
    l.local_addr().expect("local addr").port()
}

pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// A spawned process with its stdout/stderr in files.
pub struct Proc {
    pub name: String,
    pub child: Option<Child>,
    pub out: PathBuf,
    pub err: PathBuf,
    pub cmdline: String,
}

impl Proc {
    pub fn spawn(dir: &Path, name: &str, program: &str, args: &[&str]) -> Proc {
        let out = dir.join(format!("{name}.stdout"));
        let err = dir.join(format!("{name}.stderr"));
        let cmdline = format!("{program} {}", args.join(" "));
        eprintln!("[{name}] $ {cmdline}");
        let child = Command::new(program)
            .args(args)
            .current_dir(dir)
            .env("RUST_LOG", "info,zenoh=warn,zenoh_transport=warn")
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&out).expect("stdout file"))
            .stderr(std::fs::File::create(&err).expect("stderr file"))
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {cmdline}: {e}"));
        Proc { name: name.into(), child: Some(child), out, err, cmdline }
    }

    pub fn biomim(dir: &Path, name: &str, args: &[&str]) -> Proc {
        Self::spawn(dir, name, BIN, args)
    }

    pub fn stdout(&self) -> String {
        read(&self.out)
    }
    pub fn stderr(&self) -> String {
        read(&self.err)
    }

    /// Waits for exit; panics with the logs after `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> i32 {
        match self.wait_or_kill(timeout) {
            Some(code) => code,
            None => panic!("{} did not exit within {timeout:?}\n{}", self.name, self.logs()),
        }
    }

    /// Waits up to `timeout` for exit and returns its code; a process still running then is
    /// killed (SIGKILL) and reaped, and None returned.
    fn wait_or_kill(&mut self, timeout: Duration) -> Option<i32> {
        let t0 = Instant::now();
        let child = self.child.as_mut().expect("process already reaped");
        loop {
            if let Some(st) = child.try_wait().expect("try_wait") {
                self.child = None;
                return Some(st.code().unwrap_or(-1));
            }
            if t0.elapsed() > timeout {
                let _ = child.kill();
                let _ = child.wait();
                self.child = None;
                return None;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Asks the process to stop (SIGINT) and waits up to `timeout` for it; one still running
    /// then is killed (SIGKILL) and reaped. For a client whose output is all a test reads:
    /// zenoh-cli's `subscribe` once outlived 30 s after its SIGINT, with two workers, a
    /// coordinator and a router busy on two cores (session 19's first CI run on a fresh machine),
    /// although what it had received was in its stdout already. Returns whether it exited of
    /// itself.
    pub fn stop(&mut self, timeout: Duration) -> bool {
        self.signal(2);
        let exited = self.wait_or_kill(timeout).is_some();
        if !exited {
            eprintln!("{} still ran {timeout:?} after its SIGINT: killed", self.name);
        }
        exited
    }

    /// Sends a signal (SIGINT = 2, SIGKILL = 9, SIGTERM = 15).
    pub fn signal(&self, sig: i32) {
        if let Some(c) = &self.child {
            let _ = Command::new("kill").arg(format!("-{sig}")).arg(c.id().to_string()).status();
        }
    }

    pub fn is_running(&mut self) -> bool {
        match self.child.as_mut() {
            Some(c) => matches!(c.try_wait(), Ok(None)),
            None => false,
        }
    }

    pub fn logs(&self) -> String {
        format!("--- {} ($ {}) stdout ---\n{}\n--- stderr ---\n{}", self.name, self.cmdline, tail(&self.stdout(), 4000), tail(&self.stderr(), 8000))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

pub fn read(p: &Path) -> String {
    let mut s = String::new();
    if let Ok(mut f) = std::fs::File::open(p) {
        let _ = f.read_to_string(&mut s);
    }
    s
}

fn tail(s: &str, n: usize) -> &str {
    let start = s.len().saturating_sub(n);
    let mut i = start;
    while !s.is_char_boundary(i) {
        i += 1;
    }
    &s[i..]
}

/// Polls `f` until it returns Some, or panics after `timeout` with `what` and the logs.
pub fn wait_for<T>(timeout: Duration, what: &str, procs: &[&Proc], mut f: impl FnMut() -> Option<T>) -> T {
    let t0 = Instant::now();
    loop {
        if let Some(v) = f() {
            return v;
        }
        if t0.elapsed() > timeout {
            let logs: Vec<String> = procs.iter().map(|p| p.logs()).collect();
            panic!("timed out after {timeout:?} waiting for {what}\n{}", logs.join("\n"));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The Python venv with the pinned peers (made by .ci/run): `BIOMIM_VENV`, else
/// `~/.cache/biomim/venv`.
pub fn venv() -> PathBuf {
    if let Ok(v) = std::env::var("BIOMIM_VENV") {
        return PathBuf::from(v);
    }
    let home = std::env::var("HOME").unwrap_or_else(|_| "/root".into());
    PathBuf::from(home).join(".cache/biomim/venv")
}

pub fn venv_bin(name: &str) -> String {
    let p = venv().join("bin").join(name);
    assert!(
        p.exists(),
        "{} is missing: run .ci/run (or `python3 -m venv ~/.cache/biomim/venv && ~/.cache/biomim/venv/bin/pip install -r tests/python/requirements.txt`)",
        p.display()
    );
    p.display().to_string()
}

/// Reads `results.json` of a run folder.
pub fn results(run_dir: &Path) -> serde_json::Value {
    let p = run_dir.join("results.json");
    let s = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("read {}: {e}", p.display()));
    serde_json::from_str(&s).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The labels and best genomes of every step, in order.
pub fn best_genomes(results: &serde_json::Value) -> Vec<(String, String, f64)> {
    results["steps"]
        .as_array()
        .expect("steps")
        .iter()
        .map(|s| (s["label"].as_str().unwrap_or_default().to_string(), s["best_genome"].as_str().unwrap_or_default().to_string(), s["best_error"].as_f64().unwrap_or(f64::NAN)))
        .collect()
}

/// The entity paths of a Rerun recording, from the real `rerun rrd stats`.
pub fn rrd_entities(dir: &Path, rrd: &str) -> Vec<String> {
    let mut p = Proc::spawn(dir, "rrd-stats", &venv_bin("rerun"), &["rrd", "stats", rrd]);
    assert_eq!(p.wait(Duration::from_secs(120)), 0, "{}", p.logs());
    p.stdout().lines().filter_map(|l| l.strip_prefix('/').and_then(|l| l.split(':').next()).map(|e| e.to_string())).collect()
}

/// A `biomim router` listening on a free loopback port, once it listens (clients that connect
/// before fail at once, so a fixed sleep is a race); returns it and its endpoint.
pub fn start_router(dir: &Path) -> (Proc, String) {
    let ep = endpoint(free_port());
    let router = Proc::biomim(dir, "router", &["router", "--listen", &ep]);
    wait_for(Duration::from_secs(30), "the router", &[&router], || router.stderr().contains("router listening").then_some(()));
    (router, ep)
}

/// `experiments/paper.toml` with `edit` applied to its parsed table, written to `dir/name`:
/// tests set the keys they need by name, so a change of the defaults does not break them.
#[allow(dead_code)]
pub fn paper_config(dir: &Path, name: &str, edit: impl FnOnce(&mut toml::Value)) -> PathBuf {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/experiments/paper.toml")).unwrap();
    let mut v: toml::Value = toml::from_str(&text).expect("paper.toml");
    edit(&mut v);
    let p = dir.join(name);
    std::fs::write(&p, toml::to_string(&v).unwrap()).unwrap();
    p
}
