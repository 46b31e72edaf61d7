//! The liveliness token means "ready": a service that answers queries is announced only after
//! its work queryable exists, so a peer that queries the moment it sees the token is answered
//! (the race behind a CI failure: the simulator's first tick found no controller queryable).

use biomim_runtime::{live_instances, open, Mode, ServiceCtx, SessionOptions};
use std::time::Duration;

fn local() -> SessionOptions {
    SessionOptions { mode: Mode::Peer, listen: vec!["tcp/127.0.0.1:0".into()], connect: vec![], multicast: false }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_token_comes_after_the_work_queryable() {
    let s = open(&local()).await.unwrap();
    let ctx = ServiceCtx::start_serving(&s, "probe", "p1").await.unwrap();
    let probe = ("probe".to_string(), "p1".to_string());
    assert!(!live_instances(&s, Duration::from_millis(300)).await.unwrap().contains(&probe), "announced before serving");

    // Watch for the token; query the instant it appears.
    let sub = s.liveliness().declare_subscriber("biomim/alive/probe/p1").await.unwrap();
    let q = ctx.serve("biomim/probe/p1/work").await.unwrap();
    let answer = tokio::spawn(async move {
        while let Ok(query) = q.recv_async().await {
            let _ = query.reply("biomim/probe/p1/work", "here").await;
        }
    });
    let token = tokio::time::timeout(Duration::from_secs(10), sub.recv_async()).await.expect("no token").unwrap();
    assert_eq!(token.key_expr().as_str(), "biomim/alive/probe/p1");
    let replies = s.get("biomim/probe/p1/work").timeout(Duration::from_secs(5)).await.unwrap();
    let r = replies.recv_async().await.expect("the announced service did not answer");
    assert_eq!(r.result().unwrap().payload().to_bytes().as_ref(), b"here");
    assert!(live_instances(&s, Duration::from_millis(300)).await.unwrap().contains(&probe));

    // `start` (no work queryable) announces at once; a second announce changes nothing.
    let plain = ServiceCtx::start(&s, "probe", "p2").await.unwrap();
    plain.announce().await.unwrap();
    let live = live_instances(&s, Duration::from_millis(300)).await.unwrap();
    assert_eq!(live.iter().filter(|x| **x == ("probe".to_string(), "p2".to_string())).count(), 1, "{live:?}");
    answer.abort();
    drop((ctx, plain));
    s.close().await.unwrap();
}
