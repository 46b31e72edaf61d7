//! Zenoh query round trip between two processes with nothing else in it: the floor under the
//! walk's lockstep round trip (`biomim bench walk`). The reply is sent from the queryable's
//! callback and polled for `SPIN_US` before sleeping on it, as the physics service does.
//!
//! `cargo run --release -p biomim-runtime --example pingpong -- serve tcp/127.0.0.1:7601 &`
//! then `... --example pingpong -- ping tcp/127.0.0.1:7601 5000 300 [BYTES]`.
//!
//! `serve-pub` / `ping-pub` do the same round trip as two express puts (state out, targets
//! back, each to a subscriber) instead of a query and its reply: what a pub/sub lockstep would
//! cost.
use std::time::{Duration, Instant};
use zenoh::Wait;

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let serve = a.get(1).is_some_and(|x| x.starts_with("serve"));
    let pubsub = a.get(1).is_some_and(|x| x.ends_with("-pub"));
    if a.len() < 3 || (!serve && a.len() < 5) {
        anyhow::bail!("usage: pingpong serve[-pub] ENDPOINT | pingpong ping[-pub] ENDPOINT PINGS SPIN_US [BYTES]");
    }
    let ep = a[2].clone();
    let o = biomim_runtime::SessionOptions {
        mode: biomim_runtime::Mode::Peer,
        listen: if serve { vec![ep.clone()] } else { vec![] },
        connect: if serve { vec![] } else { vec![ep.clone()] },
        multicast: false,
    };
    let s = biomim_runtime::open(&o).await?;
    if serve && pubsub {
        let back = s.declare_publisher("pp/targets").express(true).await.map_err(|e| anyhow::anyhow!("{e}"))?;
        let _sub = s
            .declare_subscriber("pp/state")
            .callback(move |m| {
                let _ = back.put(m.payload().to_bytes().into_owned()).wait();
            })
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        tokio::time::sleep(Duration::from_secs(3600)).await;
        return Ok(());
    }
    if serve {
        let _q = s
            .declare_queryable("pp/tick")
            .callback(|q| {
                let p = q.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                let _ = q.reply("pp/tick", p).express(true).wait();
            })
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        tokio::time::sleep(Duration::from_secs(3600)).await;
        return Ok(());
    }
    let n: usize = a[3].parse()?;
    // The first 100 round trips warm the connection up and are not counted.
    if n <= 100 {
        anyhow::bail!("PINGS = {n}: it must be more than 100 (the first 100 are a warm-up)");
    }
    let spin = Duration::from_micros(a[4].parse()?);
    // 900 B: the size of the walk's state message without the bodies' poses.
    let size: usize = match a.get(5) {
        Some(x) => x.parse()?,
        None => 900,
    };
    tokio::time::sleep(Duration::from_millis(500)).await;
    if pubsub {
        let out = s.declare_publisher("pp/state").express(true).await.map_err(|e| anyhow::anyhow!("{e}"))?;
        let sub = s.declare_subscriber("pp/targets").await.map_err(|e| anyhow::anyhow!("{e}"))?;
        tokio::time::sleep(Duration::from_millis(500)).await;
        let mut v = Vec::new();
        for i in 0..n {
            let t0 = Instant::now();
            out.put(vec![7u8; size]).await.map_err(|e| anyhow::anyhow!("{e}"))?;
            let mut got = None;
            while t0.elapsed() < spin {
                if let Ok(Some(x)) = sub.try_recv() {
                    got = Some(x);
                    break;
                }
                std::hint::spin_loop();
            }
            if got.is_none() {
                got = tokio::time::timeout(Duration::from_secs(5), sub.recv_async()).await.ok().and_then(|r| r.ok());
            }
            if got.is_none() {
                anyhow::bail!("no reply at {i}");
            }
            if i >= 100 {
                v.push(t0.elapsed().as_secs_f64() * 1e6);
            }
        }
        v.sort_by(f64::total_cmp);
        println!(
            "pub/sub round trip µs: median {:.0}, p10 {:.0}, p90 {:.0} ({} pings, {} B, spin {:?})",
            v[v.len() / 2],
            v[v.len() / 10],
            v[v.len() * 9 / 10],
            v.len(),
            size,
            spin
        );
        return Ok(());
    }
    let q = biomim_runtime::lockstep_querier(&s, "pp/tick", Duration::from_secs(5)).await?;
    let mut v = Vec::new();
    for i in 0..n {
        let t0 = Instant::now();
        let r = q.get().payload(vec![7u8; size]).await.map_err(|e| anyhow::anyhow!("{e}"))?;
        let t1 = Instant::now();
        let mut got = None;
        while t1.elapsed() < spin {
            if let Ok(Some(x)) = r.try_recv() {
                got = Some(x);
                break;
            }
            std::hint::spin_loop();
        }
        if got.is_none() {
            got = r.recv_async().await.ok();
        }
        if got.is_none() {
            anyhow::bail!("no reply at {i}");
        }
        if i >= 100 {
            v.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    v.sort_by(f64::total_cmp);
    println!("round trip µs: median {:.0}, p10 {:.0}, p90 {:.0} ({} pings, {} B, spin {:?})", v[v.len() / 2], v[v.len() / 10], v[v.len() * 9 / 10], v.len(), size, spin);
    Ok(())
}
