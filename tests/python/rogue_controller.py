"""A misbehaving CPG controller (eclipse-zenoh, not our code): it declares itself alive and answers
every tick with a bad payload in turn: NaN targets (1e999 overflows to inf: not finite), five
targets, the wrong tick, not JSON, a rejection, a cut binary frame. The simulator must reject
each, hold its targets, count them, and finish the trial.

The lockstep is two puts: the simulator puts each state on biomim/cpg-controller/INSTANCE/tick/RUN
and the controller puts its answer on biomim/cpg-controller/INSTANCE/targets/RUN. The states come
as binary lockstep frames (protocol/src/lockstep.rs: "BMLS", version, kind, run id, tick, ...),
or as JSON from a simulator run with --lockstep-codec json; this reads the head of either.
Answers in JSON are read by the simulator whatever its codec.

With LATE_MS (`late` mode) it answers every tick with valid targets, but the ticks 5, 15, 25, ...
only after sleeping LATE_MS: past the simulator's deadline. The simulator must count the miss,
drop that answer when it comes (late, for an earlier tick) and not take it for the next tick's.

usage: rogue_controller.py ENDPOINT INSTANCE [LATE_MS]
"""
import json
import struct
import sys
import time

import zenoh

endpoint, instance = sys.argv[1], sys.argv[2]
late_ms = float(sys.argv[3]) if len(sys.argv) > 3 else None
conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
conf.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(conf)
count = [0]


def targets(run_id, tick, values):
    return json.dumps({"schema": 1, "kind": "physics.joint_targets",
                       "body": {"run_id": run_id, "tick": tick, "targets": values, "neurons": []}})


def head(data):
    """Run id and tick of a state: a lockstep frame's head, or the JSON body's fields."""
    if data[:4] == b"BMLS":
        n = data[6]
        return data[7:7 + n].decode(), struct.unpack_from("<Q", data, 7 + n)[0]
    body = json.loads(data)["body"]
    return body["run_id"], body["tick"]


def on_state(sample):
    run_id, tick = head(sample.payload.to_bytes())
    out = f"biomim/cpg-controller/{instance}/targets/{run_id}"
    if late_ms is not None:
        if tick % 10 == 5:
            time.sleep(late_ms / 1000.0)
        session.put(out, targets(run_id, tick, [0.0] * 9))
        return
    k = count[0] % 6
    count[0] += 1
    if k == 0:
        session.put(out, targets(run_id, tick, [0.1] * 8 + [1e999]).replace("Infinity", "1e999"))
    elif k == 1:
        session.put(out, targets(run_id, tick, [0.1] * 5))
    elif k == 2:
        session.put(out, targets(run_id, tick + 7, [0.1] * 9))
    elif k == 3:
        session.put(out, b"\x00not json")
    elif k == 4:
        session.put(out, json.dumps({"schema": 1, "kind": "physics.tick_rejected",
                                     "body": {"run_id": run_id, "tick": tick, "why": "rogue controller says no"}}))
    else:
        # A targets frame (kind 2) cut after its tick: no target vector follows.
        rid = run_id.encode()
        session.put(out, b"BMLS\x01\x02" + bytes([len(rid)]) + rid + struct.pack("<Q", tick))


subscriber = session.declare_subscriber(f"biomim/cpg-controller/{instance}/tick/*", on_state)
# Alive only once it listens, as the real controller: no tick finds nobody.
token = session.liveliness().declare_token(f"biomim/alive/cpg-controller/{instance}")
print("rogue controller up", flush=True)
try:
    while True:
        time.sleep(0.5)
except KeyboardInterrupt:
    pass
