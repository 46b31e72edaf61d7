"""Puts malformed payloads on the running system's keys with eclipse-zenoh (a client nobody
here wrote) and checks that every service rejects them, counts them, and goes on.

usage: malformed.py ENDPOINT RUN_ID
Prints one JSON line with what it saw; exits 1 with a message on the first failed check.
"""
import json
import sys
import time

import zenoh

endpoint, run_id = sys.argv[1], sys.argv[2]


def fail(msg):
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
conf.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(conf)


def alive():
    out = []
    for r in session.liveliness().get("biomim/alive/**", timeout=3.0):
        if r.ok is not None:
            out.append(str(r.ok.key_expr))
    return sorted(out)


def status(service, instance):
    for r in session.get(f"biomim/{service}/{instance}/status", timeout=5.0):
        if r.ok is not None:
            env = json.loads(r.ok.payload.to_bytes())
            if env.get("schema") != 1 or env.get("kind") != "status":
                fail(f"status envelope {env}")
            return env["body"]
    fail(f"no status from {service}/{instance}")


def query_eval(worker, payload):
    """Returns ('ok', body) or ('err', text) for one query on the worker's eval key."""
    for r in session.get(f"biomim/ga-worker/{worker}/eval", payload=payload, timeout=60.0):
        if r.ok is not None:
            return "ok", json.loads(r.ok.payload.to_bytes())["body"]
        return "err", r.err.payload.to_bytes().decode("utf-8", "replace")
    fail(f"no reply at all from worker {worker}")


tokens = alive()
services = {}
for t in tokens:
    _, _, svc, inst = t.split("/")
    services.setdefault(svc, []).append(inst)
for need in ("ga-coordinator", "ga-worker", "dashboard"):
    if need not in services:
        fail(f"no {need} alive; tokens: {tokens}")
worker = sorted(services["ga-worker"])[0]
dashboard = services["dashboard"][0]
coordinator = services["ga-coordinator"][0]
before_w = status("ga-worker", worker)["rejected"]
before_d = status("dashboard", dashboard)["rejected"]
gen_before = status("ga-coordinator", coordinator)["work"]


def problem(dt=0.01):
    cycle = [20.0 * __import__("math").sin(2 * 3.141592653589793 * k / 50) for k in range(50)]
    joint = lambda name: {"joint": name, "signal": "hip_flexion", "mean_deg": cycle, "sd_deg": [5.0] * 50}
    return {
        "step": "hips", "bits": 12, "range": 6.141,
        "structure": {"self_recurrent": False, "leg_links": "unidirectional"},
        "base_params": [0.0] * 193,
        "targets": {"period_s": 1.0, "joints": [joint("hip_r"), joint("hip_l")]},
        "settings": {"dt_s": dt, "transient_s": 1.0, "cycles": 1, "u0": 1.0,
                     "tau_min_s": 0.02, "tau_scale_s": 0.2},
    }


def batch(genomes, dt=0.01, schema=1, kind="ga.eval_batch"):
    body = {"run_id": "python-probe", "batch_id": 7, "step_index": 0, "generation": 0,
            "problem": problem(dt), "genomes": genomes}
    return json.dumps({"schema": schema, "kind": kind, "body": body}).encode()


good_genome = "8" * 66  # 22 genes x 12 bits = 264 bits = 66 hex digits
bad = {
    "not json": b"\x00\xffnot json at all",
    "wrong schema": batch([good_genome], schema=99),
    "wrong kind": batch([good_genome], kind="status"),
    "NaN (out-of-range literal)": batch([good_genome]).replace(b'"dt_s": 0.01', b'"dt_s": 1e999'),
    "negative dt": batch([good_genome], dt=-0.01),
    "genome too short": batch(["8" * 65]),
    "not hex": batch(["z" * 66]),
    "no genomes": batch([]),
    "a problem_id the worker was never sent": batch([good_genome]).replace(b'"problem": {', b'"problem_id": "never-sent", "unused": {'),
    "neither problem nor problem_id": batch([good_genome]).replace(b'"problem": {', b'"unused": {'),
}
seen = {}
refusals = {}
for name, payload in bad.items():
    kind, text = query_eval(worker, payload)
    if kind != "err":
        fail(f"{name}: worker answered {text!r} instead of an error")
    # The error reply is an EvalRefusal in the protocol's envelope: the kind of no, and the text.
    try:
        env = json.loads(text)
    except ValueError as e:
        fail(f"{name}: the error reply is not JSON ({e}): {text!r}")
    if env.get("schema") != 1 or env.get("kind") != "ga.eval_refusal":
        fail(f"{name}: error envelope {env}")
    seen[name] = env["body"]["error"]
    refusals[name] = env["body"]["refusal"]
# The worker still works: a good batch gets one finite error back.
kind, body = query_eval(worker, batch([good_genome]))
if kind != "ok" or len(body["errors"]) != 1 or not (body["errors"][0] >= 0):
    fail(f"good batch after the bad ones: {kind} {body}")
# A problem sent once under an id serves the next batch that names only the id, alike.
with_id = batch([good_genome]).replace(b'"problem": {', b'"problem_id": "probe-1", "problem": {')
id_only = batch([good_genome]).replace(b'"problem": {', b'"problem_id": "probe-1", "unused": {')
k1, b1 = query_eval(worker, with_id)
k2, b2 = query_eval(worker, id_only)
if k1 != "ok" or k2 != "ok" or b1["errors"] != b2["errors"] or b1["errors"] != body["errors"]:
    fail(f"problem by id: {k1} {b1} / {k2} {b2} / {body}")

# Garbage on the dashboard's subscription.
session.put(f"biomim/ga-coordinator/{coordinator}/progress/{run_id}", b"{garbage")
session.put(f"biomim/ga-coordinator/{coordinator}/progress/{run_id}",
            json.dumps({"schema": 2, "kind": "ga.generation", "body": {}}).encode())
time.sleep(1.0)
after_w = status("ga-worker", worker)["rejected"]
after_d = status("dashboard", dashboard)["rejected"]
if after_w - before_w < len(bad):
    fail(f"worker counted {after_w - before_w} rejections for {len(bad)} bad batches")
if after_d - before_d < 2:
    fail(f"dashboard counted {after_d - before_d} rejections for 2 bad samples")
# Everyone is still alive, and the coordinator moved on.
time.sleep(1.0)
if alive() != tokens:
    fail(f"liveliness changed: {tokens} -> {alive()}")
gen_after = status("ga-coordinator", coordinator)["work"]
print(json.dumps({"worker": worker, "errors": seen, "refusals": refusals, "worker_rejected": [before_w, after_w],
                  "dashboard_rejected": [before_d, after_d],
                  "coordinator_work": [gen_before, gen_after]}))
session.close()
