//! The service runtime: opening a Zenoh session from flags, the liveliness token and status
//! queryable every service instance has, counted rejection of bad payloads, and shutdown.
//!
//! Zenoh traps this module handles (NOTES.md): multicast scouting is off unless asked for
//! (it fails in containers); every session is closed before `main` returns; must-not-lose traffic
//! uses `CongestionControl::Block`.

use anyhow::{anyhow, Context, Result};
use biomim_protocol::status::Status;
use biomim_protocol::{decode, encode, keys, Message, ENCODING_JSON};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;
use tokio::sync::watch;
use zenoh::qos::CongestionControl;
use zenoh::Session;

pub use zenoh;

/// Session mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Peer,
    Client,
    Router,
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "peer" => Ok(Mode::Peer),
            "client" => Ok(Mode::Client),
            "router" => Ok(Mode::Router),
            _ => Err(format!("mode `{s}`: expected peer, client or router")),
        }
    }
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
            Mode::Router => "router",
        }
    }
}

/// How to open a session: the same for every service and every subcommand.
#[derive(Debug, Clone)]
pub struct SessionOptions {
    pub mode: Mode,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`. Empty: Zenoh's default for the mode
    /// (a random port for peers).
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Multicast scouting (off by default: it fails in containers and CI).
    pub multicast: bool,
}

impl Default for SessionOptions {
    fn default() -> Self {
        Self { mode: Mode::Peer, listen: Vec::new(), connect: Vec::new(), multicast: false }
    }
}

/// The Zenoh configuration for these options.
pub fn zenoh_config(o: &SessionOptions) -> Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: String| c.insert_json5(k, &v).map_err(|e| anyhow!("zenoh config {k} = {v}: {e}"));
    set(&mut c, "mode", format!("\"{}\"", o.mode.as_str()))?;
    for e in o.listen.iter().chain(&o.connect) {
        // Endpoints are `<proto>/<address>`; catch a plain `host:port` early with a clear error.
        if !e.contains('/') {
            return Err(anyhow!("endpoint `{e}` has no protocol: write e.g. tcp/{e}"));
        }
    }
    if !o.listen.is_empty() {
        set(&mut c, "listen/endpoints", serde_json::to_string(&o.listen)?)?;
    }
    if !o.connect.is_empty() {
        set(&mut c, "connect/endpoints", serde_json::to_string(&o.connect)?)?;
    }
    set(&mut c, "scouting/multicast/enabled", o.multicast.to_string())?;
    Ok(c)
}

/// Opens a session; the error names the endpoints.
pub async fn open(o: &SessionOptions) -> Result<Session> {
    let config = zenoh_config(o)?;
    zenoh::open(config).await.map_err(|e| anyhow!("cannot open a zenoh {} session (listen {:?}, connect {:?}): {e}", o.mode.as_str(), o.listen, o.connect))
}

/// Counters and state a service reports in its status.
#[derive(Debug)]
pub struct Counters {
    service: String,
    instance: String,
    started: Instant,
    handled: AtomicU64,
    rejected: AtomicU64,
    last_rejection: Mutex<Option<String>>,
    work: Mutex<String>,
    run_id: Mutex<Option<String>>,
}

impl Counters {
    pub fn handled(&self) {
        self.handled.fetch_add(1, Ordering::Relaxed);
    }
    /// Counts and logs a rejected payload with its key and reason; the service goes on.
    pub fn reject(&self, key: &str, reason: &str) {
        self.rejected.fetch_add(1, Ordering::Relaxed);
        tracing::warn!(service = %self.service, instance = %self.instance, %key, "rejected: {reason}");
        if let Ok(mut l) = self.last_rejection.lock() {
            *l = Some(format!("{key}: {reason}"));
        }
    }
    pub fn set_work(&self, w: impl Into<String>) {
        if let Ok(mut x) = self.work.lock() {
            *x = w.into();
        }
    }
    pub fn set_run_id(&self, r: Option<String>) {
        if let Ok(mut x) = self.run_id.lock() {
            *x = r;
        }
    }
    pub fn rejected_count(&self) -> u64 {
        self.rejected.load(Ordering::Relaxed)
    }
    pub fn status(&self) -> Status {
        Status {
            service: self.service.clone(),
            instance: self.instance.clone(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            run_id: self.run_id.lock().ok().and_then(|x| x.clone()),
            uptime_s: self.started.elapsed().as_secs_f64(),
            handled: self.handled.load(Ordering::Relaxed),
            rejected: self.rejected.load(Ordering::Relaxed),
            last_rejection: self.last_rejection.lock().ok().and_then(|x| x.clone()),
            work: self.work.lock().map(|x| x.clone()).unwrap_or_default(),
        }
    }
}

/// A running service instance: its liveliness token and status queryable live as long as this.
///
/// The liveliness token means "ready for work": peers (the GA coordinator, the physics
/// simulator, the sonar world) start querying a service as soon as they see its token. A service
/// that answers queries must therefore declare its work queryable *before* its token, or the
/// first queries find nobody and count as misses (the flake of CI run 6). [`ServiceCtx::start`]
/// announces at once (services that only publish or subscribe); [`ServiceCtx::start_serving`]
/// announces on the first [`ServiceCtx::serve`].
pub struct ServiceCtx {
    pub session: Session,
    pub service: String,
    pub instance: String,
    pub counters: Arc<Counters>,
    token: Mutex<Option<zenoh::liveliness::LivelinessToken>>,
    status_task: tokio::task::JoinHandle<()>,
    /// Keys answered with a fixed payload ([`ServiceCtx::serve_fixed`]), until the ctx goes.
    fixed: Mutex<std::collections::BTreeMap<String, zenoh::query::Queryable<()>>>,
}

/// A work queryable declared through [`ServiceCtx::serve`].
pub type WorkQueryable = zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>;

impl ServiceCtx {
    /// Declares `biomim/alive/<service>/<instance>` and answers `biomim/<service>/<instance>/status`.
    pub async fn start(session: &Session, service: &str, instance: &str) -> Result<Self> {
        let ctx = Self::start_serving(session, service, instance).await?;
        ctx.announce().await?;
        Ok(ctx)
    }

    /// Like [`ServiceCtx::start`], but the liveliness token is declared only by the first
    /// [`ServiceCtx::serve`], after the work queryable exists.
    pub async fn start_serving(session: &Session, service: &str, instance: &str) -> Result<Self> {
        biomim_protocol::check_id("instance", instance).map_err(|e| anyhow!(e))?;
        let counters = Arc::new(Counters {
            service: service.into(),
            instance: instance.into(),
            started: Instant::now(),
            handled: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            last_rejection: Mutex::new(None),
            work: Mutex::new("starting".into()),
            run_id: Mutex::new(None),
        });
        let status_key = keys::status(service, instance);
        let queryable = session.declare_queryable(&status_key).await.map_err(|e| anyhow!("declare status queryable {status_key}: {e}"))?;
        let c = counters.clone();
        let reply_key = status_key.clone();
        let status_task = tokio::spawn(async move {
            while let Ok(q) = queryable.recv_async().await {
                let body = encode(&c.status());
                // Reply on the status key itself, not the query's (possibly wildcard) key: replies
                // on one key are consolidated into one by the querier.
                if let Err(e) = q.reply(reply_key.as_str(), body).encoding(ENCODING_JSON).await {
                    tracing::debug!("status reply failed: {e}");
                }
            }
        });
        Ok(Self {
            session: session.clone(),
            service: service.into(),
            instance: instance.into(),
            counters,
            token: Mutex::new(None),
            status_task,
            fixed: Mutex::new(Default::default()),
        })
    }

    /// Declares the liveliness token (once; later calls do nothing).
    pub async fn announce(&self) -> Result<()> {
        if self.token.lock().map(|t| t.is_some()).unwrap_or(true) {
            return Ok(());
        }
        let alive = keys::alive(&self.service, &self.instance);
        let token = self.session.liveliness().declare_token(&alive).await.map_err(|e| anyhow!("declare liveliness token {alive}: {e}"))?;
        if let Ok(mut t) = self.token.lock() {
            *t = Some(token);
        }
        // Tests and people wait for this line: it comes only once the service can take work.
        tracing::info!("{} {} up (service up; liveliness {alive})", self.service, self.instance);
        Ok(())
    }

    /// Declares the service's work queryable on `key`, then announces the service.
    pub async fn serve(&self, key: &str) -> Result<WorkQueryable> {
        let q = self.session.declare_queryable(key).await.map_err(|e| anyhow!("declare {key}: {e}"))?;
        self.announce().await?;
        Ok(q)
    }
}

impl ServiceCtx {
    /// Subscribes `handler` to `key` in zenoh's receive callback, then announces the service.
    /// For lockstep loops: the answer goes out from the thread that read the sample, without a
    /// hand-over to a task (one thread wake-up less per round trip). `handler` must be quick
    /// and must not block.
    pub async fn listen_with<F>(&self, key: &str, handler: F) -> Result<zenoh::pubsub::Subscriber<()>>
    where
        F: Fn(zenoh::sample::Sample) + Send + Sync + 'static,
    {
        let sub = self.session.declare_subscriber(key).callback(handler).await.map_err(|e| anyhow!("declare subscriber {key}: {e}"))?;
        self.announce().await?;
        Ok(sub)
    }
}

impl ServiceCtx {
    /// Answers every query on `key` with `body` (a world's map, a navigator's SOM) for as long as
    /// the service lives, not only while it works: a dashboard that runs behind may ask after the
    /// run has ended. Serving a key again replaces its payload. Does not announce the service.
    pub async fn serve_fixed(&self, key: &str, body: Vec<u8>) -> Result<()> {
        let reply_key = key.to_string();
        let q = self
            .session
            .declare_queryable(key)
            .callback(move |query| {
                use zenoh::Wait;
                if let Err(e) = query.reply(reply_key.as_str(), body.clone()).encoding(ENCODING_JSON).wait() {
                    tracing::debug!("reply {reply_key}: {e}");
                }
            })
            .await
            .map_err(|e| anyhow!("declare {key}: {e}"))?;
        if let Ok(mut f) = self.fixed.lock() {
            // The old queryable (if any) is undeclared when dropped here.
            f.insert(key.to_string(), q);
        }
        Ok(())
    }
}

impl Drop for ServiceCtx {
    fn drop(&mut self) {
        self.status_task.abort();
    }
}

/// Decodes a payload, counting a rejection (with key and reason) on failure.
pub fn decode_counted<T: Message>(counters: &Counters, key: &str, bytes: &[u8]) -> Option<T> {
    match decode::<T>(bytes) {
        Ok(m) => Some(m),
        Err(e) => {
            counters.reject(key, &e.to_string());
            None
        }
    }
}

/// Puts a message that must not be lost (congestion control Block).
pub async fn put_reliable<T: Message>(session: &Session, key: &str, msg: &T) -> Result<()> {
    session.put(key, encode(msg)).encoding(ENCODING_JSON).congestion_control(CongestionControl::Block).await.map_err(|e| anyhow!("put {key}: {e}"))
}

/// A shutdown signal shared by the services of one process.
#[derive(Clone)]
pub struct Shutdown {
    tx: Arc<watch::Sender<bool>>,
    rx: watch::Receiver<bool>,
}

impl Default for Shutdown {
    fn default() -> Self {
        Self::new()
    }
}

impl Shutdown {
    pub fn new() -> Self {
        let (tx, rx) = watch::channel(false);
        Self { tx: Arc::new(tx), rx }
    }
    pub fn trigger(&self) {
        let _ = self.tx.send(true);
    }
    pub fn is_triggered(&self) -> bool {
        *self.rx.borrow()
    }
    /// Resolves once shutdown is triggered.
    pub async fn wait(&self) {
        let mut rx = self.rx.clone();
        while !*rx.borrow() {
            if rx.changed().await.is_err() {
                return;
            }
        }
    }
    /// Triggers on Ctrl-C (SIGINT) or SIGTERM.
    pub fn on_signals(&self) {
        let s = self.clone();
        tokio::spawn(async move {
            let ctrl_c = tokio::signal::ctrl_c();
            #[cfg(unix)]
            {
                let mut term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                    Ok(t) => t,
                    Err(e) => {
                        tracing::warn!("no SIGTERM handler: {e}");
                        let _ = ctrl_c.await;
                        s.trigger();
                        return;
                    }
                };
                tokio::select! { _ = ctrl_c => {}, _ = term.recv() => {} }
            }
            #[cfg(not(unix))]
            let _ = ctrl_c.await;
            tracing::info!("shutting down");
            s.trigger();
        });
    }
}

/// How many zenoh peers and routers the session is connected to now. A peer-mode session
/// opens even when none of its `connect` endpoints answers (zenoh retries them in the
/// background, which services want: their start order does not matter), so a one-shot
/// client such as `biomim status` asks this to tell "nobody there" from "nothing running".
pub async fn connected_count(session: &Session) -> usize {
    let info = session.info();
    info.peers_zid().await.count() + info.routers_zid().await.count()
}

/// Lists live instances `(service, instance)` from their liveliness tokens.
pub async fn live_instances(session: &Session, timeout: std::time::Duration) -> Result<Vec<(String, String)>> {
    let replies = session.liveliness().get(keys::alive_all("*")).timeout(timeout).await.map_err(|e| anyhow!("liveliness get: {e}"))?;
    let mut out = Vec::new();
    while let Ok(r) = replies.recv_async().await {
        if let Ok(s) = r.result() {
            if let Some((svc, inst)) = keys::parse_alive(s.key_expr().as_str()) {
                out.push((svc.to_string(), inst.to_string()));
            }
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// Queries the status of every live instance.
pub async fn statuses(session: &Session, timeout: std::time::Duration) -> Result<Vec<Status>> {
    let replies = session.get(keys::STATUS_ALL).timeout(timeout).await.map_err(|e| anyhow!("get {}: {e}", keys::STATUS_ALL))?;
    let mut out = Vec::new();
    while let Ok(r) = replies.recv_async().await {
        if let Ok(s) = r.result() {
            match decode::<Status>(&s.payload().to_bytes()) {
                Ok(st) => out.push(st),
                Err(e) => tracing::warn!(key = %s.key_expr(), "bad status reply: {e}"),
            }
        }
    }
    out.sort_by(|a, b| (&a.service, &a.instance).cmp(&(&b.service, &b.instance)));
    Ok(out)
}

/// Context for errors from zenoh calls.
pub trait ZResultExt<T> {
    fn zctx(self, what: &str) -> Result<T>;
}

impl<T, E: std::fmt::Display> ZResultExt<T> for std::result::Result<T, E> {
    fn zctx(self, what: &str) -> Result<T> {
        self.map_err(|e| anyhow!("{what}: {e}"))
    }
}

#[allow(unused_imports)]
use Context as _;

/// A publisher for lockstep round trips done as two puts (the physics simulator and the CPG
/// controller): express (not batched: one message waits for no others), and blocking rather
/// than dropping under congestion, so that no tick is lost on the way.
/// `.await` it in a task, or `.wait()` it inside a zenoh callback (the CPG controller declares
/// its answers' publisher there, once per run). `encoding` is the payloads' media type (JSON, or
/// the walking lockstep's binary frames).
pub fn lockstep_publisher<'a>(session: &'a Session, key: &str, encoding: &str) -> zenoh::pubsub::PublisherBuilder<'a, 'static> {
    session.declare_publisher(key.to_string()).encoding(zenoh::bytes::Encoding::from(encoding.to_string())).express(true).congestion_control(CongestionControl::Block)
}

/// The next sample of a lockstep subscriber, polled for up to `spin` before sleeping on it (a
/// reply that comes within `spin` is picked up without a thread wake-up); None once `deadline`
/// passes or the subscriber is gone.
pub async fn next_sample_spinning(
    samples: &zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>,
    spin: std::time::Duration,
    deadline: std::time::Instant,
) -> Option<zenoh::sample::Sample> {
    let t0 = std::time::Instant::now();
    while t0.elapsed() < spin {
        match samples.try_recv() {
            Ok(Some(s)) => return Some(s),
            Ok(None) => std::hint::spin_loop(),
            Err(_) => return None,
        }
    }
    let left = deadline.saturating_duration_since(std::time::Instant::now());
    tokio::time::timeout(left, samples.recv_async()).await.ok().and_then(|r| r.ok())
}

/// A querier for lockstep round trips (the sonar world asking the navigator): declared once, not per tick; express (not batched: one message
/// waits for no others); no consolidation, so the reply is handed over as it arrives rather than
/// when the query's final message comes.
pub async fn lockstep_querier(session: &Session, key: &str, deadline: std::time::Duration) -> Result<zenoh::query::Querier<'static>> {
    session.declare_querier(key.to_string()).timeout(deadline).express(true).await.map_err(|e| anyhow!("declare querier {key}: {e}"))
}

/// Why a query got no usable answer.
#[derive(Debug, Clone, PartialEq)]
pub enum ReplyError {
    /// No reply: the deadline passed, or nobody answers the key.
    None,
    /// The answerer replied with an error (its text).
    Error(String),
    /// A reply that is not a valid message of the expected kind.
    Invalid(String),
}

impl std::fmt::Display for ReplyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReplyError::None => write!(f, "no reply"),
            ReplyError::Error(e) => write!(f, "error reply: {e}"),
            ReplyError::Invalid(e) => write!(f, "{e}"),
        }
    }
}

/// The first reply of a query, decoded and checked as `T`: what every lockstep tick, GA batch
/// and dashboard question waits for.
pub async fn first_reply<T: Message>(replies: zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>) -> Result<T, ReplyError> {
    first_reply_spinning(replies, std::time::Duration::ZERO).await
}

/// [`first_reply`], polling the reply channel for up to `spin` before sleeping on it.
pub async fn first_reply_spinning<T: Message>(replies: zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>, spin: std::time::Duration) -> Result<T, ReplyError> {
    let mut got = None;
    if !spin.is_zero() {
        let t0 = std::time::Instant::now();
        while t0.elapsed() < spin {
            match replies.try_recv() {
                Ok(Some(r)) => {
                    got = Some(Ok(r));
                    break;
                }
                Ok(None) => std::hint::spin_loop(),
                Err(_) => {
                    got = Some(Err(()));
                    break;
                }
            }
        }
    }
    let got = match got {
        Some(g) => g,
        None => replies.recv_async().await.map_err(|_| ()),
    };
    match got {
        Ok(r) => match r.result() {
            Ok(sample) => decode::<T>(&sample.payload().to_bytes()).map_err(|e| ReplyError::Invalid(e.to_string())),
            Err(e) => Err(ReplyError::Error(String::from_utf8_lossy(&e.payload().to_bytes()).into_owned())),
        },
        Err(_) => Err(ReplyError::None),
    }
}
