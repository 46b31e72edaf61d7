//! The SOM navigator service and the sonar world of the physics simulator, in lockstep over
//! Zenoh (issue 4). Each tick the world queries the navigator's `step` queryable with the sonar
//! reading and applies the heading of the reply; a reply that misses the deadline or is invalid
//! leaves the robot stopped for that tick (heading (0, 0)), counted in the world's status. Both
//! sides run [`Navigator::step`] and [`SonarWorld::step`], the code of the pure
//! [`crate::navigation::lockstep`], so one process and two give the same trajectory.

use crate::navigation::Navigator;
use anyhow::{anyhow, Result};
use biomim_protocol::som::{applied, navigator_step, som_view, sonar_reading, world_map, AppliedHeading, HeadingCommand, PoseMsg, SonarReading, NAVIGATOR};
use biomim_protocol::{decode, encode, keys, ENCODING_JSON};
use biomim_runtime::zenoh::sample::SampleKind;
use biomim_runtime::{ReplyError, ServiceCtx, Shutdown, ZResultExt};
use biomim_sim_sonar::SonarWorld;
use serde::Serialize;
use std::time::Duration;

/// Runs the navigator until shutdown.
pub async fn run_navigator(ctx: ServiceCtx, mut nav: Navigator, shutdown: Shutdown) -> Result<()> {
    // The SOR map for dashboards, served before the navigator announces itself.
    if let Some(view) = nav.som_view() {
        ctx.serve_fixed(&som_view(&ctx.instance), encode(&view)).await?;
    }
    let key = navigator_step(&ctx.instance);
    let q = ctx.serve(&key).await?;
    let c = ctx.counters.clone();
    c.set_work(format!("navigating with the {} controller", nav.controller.name()));
    loop {
        let query = tokio::select! {
            q = q.recv_async() => match q { Ok(q) => q, Err(_) => break },
            _ = shutdown.wait() => break,
        };
        let bytes = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
        let reply = decode::<SonarReading>(&bytes).map_err(|e| e.to_string()).and_then(|r| nav.step(&r).map_err(|e| e.to_string()));
        match reply {
            Ok(cmd) => {
                c.handled();
                let _ = query.reply(key.as_str(), encode(&cmd)).encoding(ENCODING_JSON).express(true).await;
            }
            Err(why) => {
                c.reject(&key, &why);
                let _ = query.reply_err(format!("{key}: {why}")).await;
            }
        }
    }
    Ok(())
}

#[derive(Debug, Clone)]
pub struct WorldOptions {
    pub run_id: String,
    pub navigator: String,
    pub deadline: Duration,
    pub steps: u64,
    pub navigator_wait: Duration,
}

#[derive(Debug, Clone, Serialize)]
pub struct WorldOutcome {
    pub steps: u64,
    pub collisions: u64,
    pub deadline_misses: u64,
    pub rejected_replies: u64,
    /// Pose (x, y, θ) after every step.
    pub trajectory: Vec<[f64; 3]>,
}

/// Runs the sonar world against a navigator over the bus.
pub async fn run_sonar_world(ctx: &ServiceCtx, world: &mut SonarWorld, opts: &WorldOptions, shutdown: Shutdown) -> Result<WorldOutcome> {
    let s = &ctx.session;
    let c = &ctx.counters;
    c.set_run_id(Some(opts.run_id.clone()));
    let alive_key = keys::alive(NAVIGATOR, &opts.navigator);
    let alive = s.liveliness().declare_subscriber(&alive_key).history(true).await.zctx("liveliness subscriber")?;
    match tokio::time::timeout(opts.navigator_wait, alive.recv_async()).await {
        Ok(Ok(sm)) if sm.kind() == SampleKind::Put => {}
        _ => return Err(anyhow!("no SOM navigator `{}` alive within {:.0} s", opts.navigator, opts.navigator_wait.as_secs_f64())),
    }
    let key = navigator_step(&opts.navigator);
    let querier = biomim_runtime::lockstep_querier(s, &key, opts.deadline).await?;
    // Telemetry publishers, declared once for the run (not a key resolved per put, per tick).
    let telemetry = s.declare_publisher(sonar_reading(&ctx.instance, &opts.run_id)).encoding(ENCODING_JSON).await.zctx("reading publisher")?;
    let applied_pub = s.declare_publisher(applied(&ctx.instance, &opts.run_id)).encoding(ENCODING_JSON).await.zctx("applied publisher")?;
    // The map for dashboards, for as long as the service lives (a recorder behind the run asks
    // for it when it first sees the run's readings).
    ctx.serve_fixed(&world_map(&ctx.instance), encode(&crate::navigation::world_map_view(world))).await?;
    let mut reading = world.reading();
    let mut out = WorldOutcome { steps: 0, collisions: 0, deadline_misses: 0, rejected_replies: 0, trajectory: Vec::new() };
    for _ in 0..opts.steps {
        if shutdown.is_triggered() {
            return Err(anyhow!("interrupted at step {}", out.steps));
        }
        let tick = world.tick();
        let p = world.pose();
        let msg =
            SonarReading { run_id: opts.run_id.clone(), tick, ranges_m: reading.ranges_m.to_vec(), target: None, pose: Some(PoseMsg { x_m: p.x_m, y_m: p.y_m, theta: p.theta }) };
        let payload = encode(&msg);
        let _ = telemetry.put(payload.clone()).await;
        let (mut heading, mut winner) = ([0.0, 0.0], None);
        let outcome = match query(&querier, &key, payload).await {
            Ok(cmd) if cmd.tick == tick && cmd.run_id == opts.run_id => {
                heading = cmd.heading;
                winner = cmd.winner;
                c.handled();
                "ok"
            }
            Ok(cmd) => {
                out.rejected_replies += 1;
                c.reject(&key, &format!("heading for tick {} at tick {tick}", cmd.tick));
                "rejected"
            }
            Err(None) => {
                out.deadline_misses += 1;
                c.reject(&key, &format!("deadline missed at tick {tick}: robot held"));
                "deadline"
            }
            Err(Some(why)) => {
                out.rejected_replies += 1;
                c.reject(&key, &format!("tick {tick}: {why}"));
                "rejected"
            }
        };
        let o = world.step(heading).map_err(|e| anyhow!("sonar world: {e}"))?;
        out.collisions += u64::from(o.collided);
        let done = AppliedHeading {
            run_id: opts.run_id.clone(),
            tick,
            navigator: opts.navigator.clone(),
            heading,
            winner,
            outcome: outcome.into(),
            collided: o.collided,
            collisions: out.collisions,
        };
        // Telemetry: may drop.
        let _ = applied_pub.put(encode(&done)).await;
        out.steps += 1;
        out.trajectory.push([o.pose.x_m, o.pose.y_m, o.pose.theta]);
        reading = o.reading;
        if out.steps % 500 == 0 {
            c.set_work(format!("step {}/{}, {} collisions", out.steps, opts.steps, out.collisions));
        }
    }
    c.set_work(format!("done: {} steps, {} collisions", out.steps, out.collisions));
    Ok(out)
}

async fn query(q: &biomim_runtime::zenoh::query::Querier<'_>, key: &str, payload: Vec<u8>) -> Result<HeadingCommand, Option<String>> {
    let replies = q.get().payload(payload).encoding(ENCODING_JSON).await.map_err(|e| Some(format!("get {key}: {e}")))?;
    biomim_runtime::first_reply::<HeadingCommand>(replies).await.map_err(|e| match e {
        ReplyError::None => None,
        ReplyError::Error(e) => Some(format!("navigator error: {e}")),
        ReplyError::Invalid(e) => Some(e),
    })
}
