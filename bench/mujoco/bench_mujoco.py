#!/usr/bin/env python3
"""biomim's biped (rapier3d) against MuJoCo on an equivalent model: physics steps per second.

The model comes from `biomim bench export-biped` (segments, masses, joints, PD gains, time step;
sim/biped/src/lib.rs builds the same thing in rapier). This script builds the equivalent MJCF,
times MuJoCo on it (standing and a walking-like target pattern, four ways of running the PD law),
runs `biomim bench walk` for our figure, and prints and saves the comparison.

Usage: bench_mujoco.py [--biomim BIN] [--seconds 120] [--repeats 3] [--run-dir DIR] [--out JSON]
                       [--write-mjcf XML]
(see bench/mujoco/README.md).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
DEFAULT_BIN = Path("/work/biomim-target/release/biomim")

JOINTS = ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l", "waist_tilt", "waist_obliquity", "waist_rotation"]
# Joint convention → rotation about the MJCF axis: knee flexion is rotation about −Z (lib.rs).
AXES = {
    "hip": "0 0 1",
    "knee": "0 0 -1",
    "ankle": "0 0 1",
    "waist_tilt": "0 0 1",
    "waist_obliquity": "1 0 0",
    "waist_rotation": "0 1 0",
}


# ----------------------------------------------------------------------------------------------
# The model
# ----------------------------------------------------------------------------------------------


def f(x: float) -> str:
    return repr(float(x))


def vec(*xs: float) -> str:
    return " ".join(f(x) for x in xs)


def geometry(cfg: dict) -> dict:
    """Segment sizes and masses exactly as Biped::new computes them (sim/biped/src/lib.rs)."""
    h, m = cfg["height_m"], cfg["mass_kg"]
    g = dict(
        thigh_l=0.245 * h,
        shank_l=0.246 * h,
        foot_l=0.152 * h,
        ankle_h=0.039 * h,
        hip_w=0.191 * h,
        r_thigh=0.06,
        r_shank=0.045,
        pelvis_h=0.10,
        upper_h=0.50,
        # The waist links (3 kg each, `link_mass` in lib.rs) and, in free mode, the hip links
        # (1 kg each, between the ab/adduction and flexion hinges, taken from the pelvis).
        link_m=3.0,
        hip_link_m=1.0 if cfg["mode"] == "free" else 0.0,
        # With `hip_rotation` (free mode): a yaw link of 0.5 kg per hip ahead of the
        # ab/adduction hinge, also taken from the pelvis.
        yaw_link_m=0.5 if cfg.get("hip_rotation") else 0.0,
    )
    g["m_pelvis"] = 0.1117 * m - 2.0 * (g["hip_link_m"] + g["yaw_link_m"])
    g["m_upper"] = 0.4911 * m - 2.0 * g["link_m"]
    g["m_thigh"] = 0.1416 * m
    g["m_shank"] = 0.0433 * m
    g["m_foot"] = 0.0137 * m
    g["hip_y"] = g["ankle_h"] + g["shank_l"] + g["thigh_l"]
    g["pelvis_y"] = g["hip_y"] + g["pelvis_h"] / 2.0
    g["heel_len"] = 0.25 * g["foot_l"] + 0.02
    g["toe_len"] = g["foot_l"] - g["heel_len"]
    return g


INTEGRATOR = "implicitfast"


def build_mjcf(export: dict, actuator: str = "motor", integrator: str = INTEGRATOR) -> str:
    """The MJCF of the exported biped.

    Frame: the same as ours (Y up, X forward, Z lateral), gravity along −Y, so every position,
    axis and quaternion carries over unchanged. `actuator`:
    - "motor": torque actuators (gear 1, ctrlrange ±τ_max); the whole PD law runs in Python and
      writes τ into data.ctrl (explicit in q̇).
    - "motor_damped": the same motors, plus the damping c as the joints' MuJoCo `damping` (which
      MuJoCo integrates implicitly); Python writes only clip(k(q* − q), ±τ_max).
    - "pd": MuJoCo's built-in PD, a general actuator with force = k·ctrl − k·q − c·q̇,
      ctrl = target, forcerange ±τ_max, i.e. clamp(k(q* − q) − c q̇, ±τ_max), evaluated inside
      mj_step; with the implicitfast integrator its velocity term is implicit, like rapier's
      position motor (a soft velocity constraint).
    """
    cfg = export["config"]
    g = geometry(cfg)
    sag = cfg["mode"] == "sagittal"
    mu = cfg["friction"]
    slope = math.radians(cfg["slope_deg"])
    spec = joint_specs(cfg)
    # Free mode: the light links' inertia is set (lib.rs `link_inertia_kg_m2`; 0: their boxes').
    li = cfg.get("link_inertia_kg_m2", 0.0) if not sag else 0.0

    def link_inertial(mass: float) -> str:
        return f'<inertial pos="0 0 0" mass="{f(mass)}" diaginertia="{vec(li, li, li)}"/>' if li > 0 else ""

    def hinge(name: str, axis_key: str) -> str:
        j = spec[name]
        damping = f' damping="{f(j["c"])}"' if actuator == "motor_damped" else ""
        return f'<joint name="{name}" type="hinge" axis="{AXES[axis_key]}" range="{f(j["min"])} {f(j["max"])}" limited="true"{damping}/>'

    # Floor: our ground is a box whose top face is the plane y = 0, rotated about Z by the slope.
    # An MJCF plane's normal is its local z; zaxis = the rotated +Y.
    n = (-math.sin(slope), math.cos(slope), 0.0)
    lines = [
        '<mujoco model="biomim_biped">',
        '  <compiler angle="radian" autolimits="true"/>',
        # Default solver settings except the time step, gravity and the integrator (the MuJoCo
        # defaults are stated in the README: Newton solver, pyramidal cone, 100 iterations, tol
        # 1e-8). implicitfast instead of the default Euler: with Euler the PD damping is explicit
        # and unstable at dt = 2.5 ms for the feet (c·dt/I ≈ 20), see the README.
        f'  <option timestep="{f(cfg["dt_s"])}" gravity="0 -9.81 0" integrator="{integrator}"/>',
        "  <default>",
        # Body parts touch the ground only, never each other (lib.rs collision groups): a contact
        # needs contype of one & conaffinity of the other, so body geoms (2, 1) meet the floor
        # (1, 1) and not one another. Without it the free model's waist links, which sit inside
        # the pelvis and the upper body, made 12 contacts more per tick than ours has.
        f'    <geom friction="{f(mu)} 0.005 0.0001" condim="3" contype="2" conaffinity="1"/>',
        "  </default>",
        "  <worldbody>",
        f'    <geom name="floor" type="plane" size="0 0 1" zaxis="{vec(*n)}" friction="{f(mu)} 0.005 0.0001" contype="1" conaffinity="1"/>',
        f'    <body name="pelvis" pos="{vec(0, g["pelvis_y"], 0)}">',
    ]
    if sag:
        # Planar root: our sagittal mode locks the pelvis' Z translation and X/Y rotation.
        lines += [
            '      <joint name="root_x" type="slide" axis="1 0 0"/>',
            '      <joint name="root_y" type="slide" axis="0 1 0"/>',
            '      <joint name="root_rz" type="hinge" axis="0 0 1"/>',
        ]
    else:
        lines += ['      <freejoint name="root"/>']
    ph = g["pelvis_h"] / 2.0
    lines += [
        f'      <geom name="pelvis" type="box" size="{vec(0.08, ph, g["hip_w"] / 2.0)}" mass="{f(g["m_pelvis"])}"/>',
        # Waist: pelvis → waist_1 (tilt, Z) → waist_2 (obliquity, X) → upper body (rotation, Y),
        # all three hinges at the pelvis top centre. Sagittal: obliquity and rotation are locked
        # (limits [0, 0] in lib.rs), so those two hinges are omitted (waist_2 and the upper body are
        # welded to waist_1).
        f'      <body name="waist_1" pos="{vec(0, ph, 0)}">',
        "        " + hinge("waist_tilt", "waist_tilt"),
        "        " + link_inertial(g["link_m"]),
        f'        <geom name="waist_1" type="box" size="0.03 0.03 0.03" mass="{f(g["link_m"])}"/>',
        '        <body name="waist_2" pos="0 0 0">',
    ]
    if not sag:
        lines.append("          " + hinge("waist_obliquity", "waist_obliquity"))
        lines.append("          " + link_inertial(g["link_m"]))
    lines += [
        f'          <geom name="waist_2" type="box" size="0.03 0.03 0.03" mass="{f(g["link_m"])}"/>',
        '          <body name="upper_body" pos="0 0 0">',
    ]
    if not sag:
        lines.append("            " + hinge("waist_rotation", "waist_rotation"))
    uh = g["upper_h"] / 2.0
    lines += [
        f'            <geom name="upper_body" type="box" pos="{vec(0, uh, 0)}" size="{vec(0.10, uh, 0.15)}" mass="{f(g["m_upper"])}"/>',
        "          </body>",
        "        </body>",
        "      </body>",
    ]
    for side, nm in ((-1.0, "r"), (1.0, "l")):
        z = side * g["hip_w"] / 2.0
        tl, sl, rt, rs = g["thigh_l"], g["shank_l"], g["r_thigh"], g["r_shank"]
        hl, tol, ah = g["heel_len"], g["toe_len"], g["ankle_h"]
        fm = g["m_foot"]
        hip_at = vec(0, -ph, z)
        close = []
        def light_link(body: str, joint: str, axis: str, mass: float) -> list[str]:
            """A light link's body (a 0.03 m cube that touches nothing) at `hip_at`, hinged to
            its parent by `joint` (the hip's rotation or ab/adduction; lib.rs)."""
            j = spec[joint]
            return [
                f'      <body name="{body}" pos="{hip_at}">',
                f'        <joint name="{joint}" type="hinge" axis="{axis}" range="{f(j["min"])} {f(j["max"])}" limited="true"'
                + (f' damping="{f(j["c"])}"' if actuator == "motor_damped" else "") + "/>",
                "        " + link_inertial(mass),
                f'        <geom name="{body}" type="box" size="0.03 0.03 0.03" mass="{f(mass)}" contype="0" conaffinity="0"/>',
            ]

        if not sag and g["yaw_link_m"] > 0.0:
            # Hip rotation: a yaw hinge (about Y, external positive: −side) from the pelvis to
            # the yaw link, the ab/adduction hinge hanging from it.
            lines += light_link(f"hip_yaw_{nm}", f"hip_rot_{nm}", vec(0, -side, 0), g["yaw_link_m"])
            hip_at, close = "0 0 0", ["      </body>"]
        if not sag:
            # Free mode: ab/adduction (about X, outward positive: −side) from the pelvis (or the
            # yaw link) to the hip link, then flexion from the link.
            lines += light_link(f"hip_{nm}", f"hip_abd_{nm}", vec(-side, 0, 0), g["hip_link_m"])
            hip_at, close = "0 0 0", close + ["      </body>"]
        lines += [
            # Body frames sit at the joints: hip at the pelvis bottom, knee at the thigh bottom,
            # ankle at the shank bottom (lib.rs anchors). Capsules: half-height L/2 − r, radius r,
            # centred on the segment, i.e. from y = −r to y = −(L − r) below the proximal joint.
            f'      <body name="thigh_{nm}" pos="{hip_at}">',
            "        " + hinge(f"hip_{nm}", "hip"),
            f'        <geom name="thigh_{nm}" type="capsule" fromto="{vec(0, -rt, 0, 0, -(tl - rt), 0)}" size="{f(rt)}" mass="{f(g["m_thigh"])}"/>',
            f'        <body name="shank_{nm}" pos="{vec(0, -tl, 0)}">',
            "          " + hinge(f"knee_{nm}", "knee"),
            f'          <geom name="shank_{nm}" type="capsule" fromto="{vec(0, -rs, 0, 0, -(sl - rs), 0)}" size="{f(rs)}" mass="{f(g["m_shank"])}"/>',
            f'          <body name="foot_{nm}" pos="{vec(0, -sl, 0)}">',
            "            " + hinge(f"ankle_{nm}", "ankle"),
            f'            <geom name="heel_{nm}" type="box" pos="{vec(-hl / 2.0 + 0.02, -ah / 2.0, 0)}" size="{vec(hl / 2.0, ah / 2.0, 0.05)}" mass="{f(fm * hl / g["foot_l"])}"/>',
            f'            <geom name="toe_{nm}" type="box" pos="{vec(0.02 + tol / 2.0, -ah / 2.0, 0)}" size="{vec(tol / 2.0, ah / 2.0, 0.05)}" mass="{f(fm * tol / g["foot_l"])}"/>',
            "          </body>",
            "        </body>",
            "      </body>",
        ] + close
    lines += ["    </body>", "  </worldbody>", "  <actuator>"]
    for name in actuated(cfg):
        j = spec[name]
        t = f(j["tau_max"])
        if actuator in ("motor", "motor_damped"):
            lines.append(f'    <motor name="{name}" joint="{name}" gear="1" ctrlrange="-{t} {t}" ctrllimited="true"/>')
        else:
            k, c = f(j["k"]), f(j["c"])
            lines.append(
                f'    <general name="{name}" joint="{name}" gear="1" gaintype="fixed" biastype="affine" '
                f'gainprm="{k}" biasprm="0 -{k} -{c}" ctrlrange="{f(j["min"])} {f(j["max"])}" ctrllimited="true" '
                f'forcerange="-{t} {t}" forcelimited="true"/>'
            )
    lines += ["  </actuator>", "</mujoco>"]
    return "\n".join(lines) + "\n"


def actuated(cfg: dict) -> list[str]:
    """The joints with a hinge in the MJCF (sagittal: the waist obliquity and rotation are locked;
    free: the two hip ab/adduction hinges too)."""
    if cfg["mode"] == "sagittal":
        return [j for j in JOINTS if j not in ("waist_obliquity", "waist_rotation")]
    return list(JOINTS) + ["hip_abd_r", "hip_abd_l"] + (["hip_rot_r", "hip_rot_l"] if cfg.get("hip_rotation") else [])


def joint_specs(cfg: dict) -> dict:
    """k, c, τ_max and range per MJCF joint name: the nine of the network, and in free mode the
    hip ab/adduction (`hip_abduction`, one spec for both sides)."""
    spec = dict(zip(JOINTS, cfg["joints"]))
    if cfg["mode"] != "sagittal":
        spec["hip_abd_r"] = spec["hip_abd_l"] = cfg["hip_abduction"]
    if cfg.get("hip_rotation"):
        spec["hip_rot_r"] = spec["hip_rot_l"] = cfg["hip_rotation"]
    return spec


# ----------------------------------------------------------------------------------------------
# Target patterns (rad, joint convention), one value per control tick
# ----------------------------------------------------------------------------------------------


def targets_standing(t: float) -> dict:
    return {}


def targets_walking(t: float) -> dict:
    """Walking-like: hips ±0.3 rad at 1 Hz in anti-phase, knees bent 0.3 rad plus 0.3·max(0, ·) in
    each leg's swing half, ankles and waist at 0."""
    s = math.sin(2.0 * math.pi * t)
    return {
        "hip_r": 0.3 * s,
        "hip_l": -0.3 * s,
        "knee_r": 0.3 + 0.3 * max(0.0, s),
        "knee_l": 0.3 + 0.3 * max(0.0, -s),
    }


PATTERNS = {"standing": targets_standing, "walking_like": targets_walking}


# ----------------------------------------------------------------------------------------------
# MuJoCo runs
# ----------------------------------------------------------------------------------------------


class Sim:
    def __init__(self, export: dict, actuator: str, integrator: str = INTEGRATOR):
        self.cfg = export["config"]
        self.xml = build_mjcf(export, actuator, integrator)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        names = actuated(self.cfg)
        spec = joint_specs(self.cfg)
        self.names = names
        self.qadr = np.array([self.model.jnt_qposadr[self.model.joint(n).id] for n in names])
        self.vadr = np.array([self.model.jnt_dofadr[self.model.joint(n).id] for n in names])
        self.k = np.array([spec[n]["k"] for n in names])
        self.c = np.array([spec[n]["c"] for n in names])
        self.tau = np.array([spec[n]["tau_max"] for n in names])
        self.lo = np.array([spec[n]["min"] for n in names])
        self.hi = np.array([spec[n]["max"] for n in names])
        self.pelvis = self.model.body("pelvis").id

    def target_vector(self, d: dict) -> np.ndarray:
        # Clamped to the joint limits, as Biped::set_targets does.
        return np.clip(np.array([d.get(n, 0.0) for n in self.names]), self.lo, self.hi)

    def total_mass(self) -> float:
        return float(self.model.body_mass.sum())

    def pelvis_height(self) -> float:
        return float(self.data.xpos[self.pelvis][1])


# A trial that falls (pelvis below this height) restarts from the initial pose, as the closed loop
# of `biomim bench walk` restarts walking trials after falls: the timed motion stays that of an
# upright biped instead of a body lying on the floor.
FALL_M = 0.5


def _reset(m, d) -> None:
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)


VARIANTS = {
    # name: (actuator mode, label for the table)
    "builtin_pd": ("pd", "MuJoCo, built-in PD actuators, targets per tick (peer)"),
    "python_pd_every_step": ("motor", "MuJoCo, full PD law in Python every step (explicit)"),
    "python_pd_every_step_implicit_damping": ("motor_damped", "MuJoCo, k-term in Python every step, c as joint damping"),
    "python_pd_per_tick_implicit_damping": ("motor_damped", "MuJoCo, k-term in Python per tick (held), c as joint damping"),
}


def run_mujoco(export: dict, variant: str, pattern: str, seconds: float) -> dict:
    """One timed run of `seconds` simulated; the timer covers the stepping loop only (model
    compilation excluded), including the target pattern and any PD arithmetic in Python.

    - "builtin_pd": MuJoCo's own PD actuators (clamp(k(ctrl − q) − c q̇, ±τ_max), evaluated inside
      every mj_step in C, velocity term implicit); Python sets the targets once per control tick
      and calls mj_step(m, d, nstep=substeps). The same work as our `bench walk` physics figure
      (targets per tick, PD law every physics step inside the engine): the like-for-like peer.
    - "python_pd_every_step": torque motors; every physics step Python reads q, q̇, computes
      τ = clip(k(q* − q) − c q̇, ±τ_max) with numpy, writes data.ctrl and calls mj_step once: our
      control law at our rate, with the interpreter in the loop. The damping is explicit here, and
      at dt = 2.5 ms that is unstable for the light feet (the biped shakes and falls), so its
      figure is for a different motion; reported for completeness.
    - "python_pd_every_step_implicit_damping": as above, but c q̇ is MuJoCo's joint damping
      (implicit) and Python writes clip(k(q* − q), ±τ_max): stable; the clamp covers the spring
      term only.
    - "python_pd_per_tick_implicit_damping": the spring term computed once per control tick and
      held for its substeps (mj_step(m, d, nstep=substeps)), damping as above: the cheapest
      Python-side loop, a zero-order-hold version of the law.
    """
    mode = VARIANTS[variant][0]
    sim = Sim(export, mode)
    m, d = sim.model, sim.data
    sub = int(sim.cfg["substeps"])
    dt = float(sim.cfg["dt_s"])
    ticks = int(round(seconds / (dt * sub)))
    targets_of = PATTERNS[pattern]
    qadr, vadr, k, c, tau = sim.qadr, sim.vadr, sim.k, sim.c, sim.tau
    step = mujoco.mj_step
    tick_s = dt * sub
    h2 = None
    h2_tick = int(round(2.0 / tick_s))
    pelvis = sim.pelvis
    mujoco.mj_forward(m, d)
    h0 = sim.pelvis_height()
    ctrl, qpos, qvel, xpos = d.ctrl, d.qpos, d.qvel, d.xpos
    ncon = 0
    falls = 0
    reset = _reset
    c0 = time.process_time()
    t0 = time.perf_counter()
    if variant == "builtin_pd":
        for i in range(ticks):
            ctrl[:] = sim.target_vector(targets_of(i * tick_s))
            step(m, d, sub)
            ncon += d.ncon
            if i + 1 == h2_tick:
                h2 = float(xpos[pelvis][1])
            if xpos[pelvis][1] < FALL_M:
                falls += 1
                reset(m, d)
    elif variant == "python_pd_every_step":
        for i in range(ticks):
            q_star = sim.target_vector(targets_of(i * tick_s))
            for _ in range(sub):
                np.clip(k * (q_star - qpos[qadr]) - c * qvel[vadr], -tau, tau, out=ctrl)
                step(m, d)
            ncon += d.ncon
            if i + 1 == h2_tick:
                h2 = float(xpos[pelvis][1])
            if xpos[pelvis][1] < FALL_M:
                falls += 1
                reset(m, d)
    elif variant == "python_pd_every_step_implicit_damping":
        for i in range(ticks):
            q_star = sim.target_vector(targets_of(i * tick_s))
            for _ in range(sub):
                np.clip(k * (q_star - qpos[qadr]), -tau, tau, out=ctrl)
                step(m, d)
            ncon += d.ncon
            if i + 1 == h2_tick:
                h2 = float(xpos[pelvis][1])
            if xpos[pelvis][1] < FALL_M:
                falls += 1
                reset(m, d)
    elif variant == "python_pd_per_tick_implicit_damping":
        for i in range(ticks):
            q_star = sim.target_vector(targets_of(i * tick_s))
            np.clip(k * (q_star - qpos[qadr]), -tau, tau, out=ctrl)
            step(m, d, sub)
            ncon += d.ncon
            if i + 1 == h2_tick:
                h2 = float(xpos[pelvis][1])
            if xpos[pelvis][1] < FALL_M:
                falls += 1
                reset(m, d)
    else:
        raise ValueError(variant)
    elapsed = time.perf_counter() - t0
    cpu = time.process_time() - c0
    steps = ticks * sub
    warnings = {mujoco.mjtWarning(i).name: int(d.warning[i].number) for i in range(len(d.warning)) if d.warning[i].number}
    return {
        "steps": steps,
        "seconds_wall": elapsed,
        "steps_per_s": steps / elapsed,
        "steps_per_cpu_s": steps / cpu if cpu > 0 else None,
        "real_time_factor": steps * dt / elapsed,
        "pelvis_height_start_m": h0,
        "pelvis_height_2s_m": h2,
        "pelvis_height_end_m": sim.pelvis_height(),
        "finite": bool(np.all(np.isfinite(d.qpos))),
        "mean_contacts_per_tick": ncon / max(ticks, 1),
        "falls": falls,
        "warnings": warnings,
    }


# ----------------------------------------------------------------------------------------------
# biomim runs
# ----------------------------------------------------------------------------------------------


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def export_biped(bin_: Path, tmp: Path, run_dir: Path) -> dict:
    """The biped that `bench walk --from run_dir` stands (the run's mode, joints, solver settings)."""
    out = tmp / "biped.json"
    subprocess.run([str(bin_), "bench", "export-biped", "--from", str(run_dir), "--out", str(out)], check=True, capture_output=True, text=True)
    return json.loads(out.read_text())


def body_mass_deviation(export: dict, sim: "Sim") -> tuple[float, str]:
    """Largest |mass difference| (kg) of a body between rapier (the export) and MuJoCo, and
    which. Sagittal mode welds the waist links into rapier's upper body; MuJoCo has them as two
    welded bodies, so they are summed there."""
    m = sim.model
    mj = {m.body(i).name: float(m.body_mass[i]) for i in range(m.nbody)}
    if export["config"]["mode"] == "sagittal":
        mj["upper_body"] += mj.pop("waist_1") + mj.pop("waist_2")
    worst, which = 0.0, ""
    for name, mass in export["body_masses_kg"].items():
        d = abs(mass - mj.get(name, 0.0))
        if d > worst:
            worst, which = d, name
    return worst, which


def ensure_run_dir(bin_: Path, run_dir: Path | None, tmp: Path) -> Path:
    if run_dir is not None and (run_dir / "results.json").exists():
        return run_dir
    ga = run_dir if run_dir is not None else tmp / "ga"
    port = free_port()
    # No step (vi): the physics rate does not depend on the walk's tuning, and step (vi) with its
    # 60 s replicas takes many minutes.
    cmd = [str(bin_), "run", "--generations", "3", "--population", "30", "--no-compare", "--no-walk-step", "--no-walk",
           "--no-navigate", "--no-plan", "--listen", f"tcp/127.0.0.1:{port}", "--run-dir", str(ga)]
    print(f"making a GA run folder for `bench walk` (a short GA, ~1 min): {' '.join(cmd)}", file=sys.stderr)
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
    if r.returncode != 0 or not (ga / "results.json").exists():
        sys.exit(f"biomim run failed ({r.returncode}):\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    return ga


PHYS_RE = re.compile(r"biped physics, in-process: ([\d.]+) steps/s \(dt ([\d.e-]+) s, (\d+) bodies, (\w+) mode, (\w+) joints, (\d+) solver iterations × (\d+) PGS sweeps(?:, (\d+) stabilization sweep\(s\), friction solved ([\w ]+))?\), real-time factor ([\d.]+)")
FALL_RE = re.compile(r"biped standing on zero targets for [\d.]+ s: it (stays up|falls at ([\d.]+) s)")
LOOP_RE = re.compile(r"closed loop in-process: ([\d.]+) control ticks/s")


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a live process (all its threads), from /proc (Linux)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def run_biomim(bin_: Path, run_dir: Path, seconds: float, cfg: dict) -> dict:
    """`biomim bench walk`; parses its physics line. Besides its own (wall-clock) figure, reads the
    process' CPU time the moment that first line appears (Rust's stdout is line-buffered): the
    physics loop is all the process has done by then but for start-up and loading the run folder
    (milliseconds), so steps / CPU time is a rate that the machine's load affects much less."""
    # stderr to a file, not a pipe: the rest of stdout is read through the same buffered reader
    # as the first line (`communicate()` would bypass it and lose whatever it had buffered past
    # that line, such as the standing line printed right after it).
    with tempfile.TemporaryFile(mode="w+") as err_file:
        # --physics-only: no bus measurements after the physics, so the round's MuJoCo peer (run
        # next) follows our physics within a second, not after half a minute of other work.
        p = subprocess.Popen([str(bin_), "bench", "walk", "--from", str(run_dir), "--seconds", str(seconds), "--physics-only"],
                             stdout=subprocess.PIPE, stderr=err_file, text=True,
                             env={**os.environ, "RUST_LOG": "warn"})
        first = p.stdout.readline()
        cpu = _cpu_seconds(p.pid)
        rest = p.stdout.read()
        p.wait()
        err_file.seek(0)
        err = err_file.read()
    out = first + rest
    if p.returncode != 0:
        sys.exit(f"biomim bench walk failed ({p.returncode}):\n{out}\n{err[-2000:]}")
    mp = PHYS_RE.search(first)
    if not mp:
        sys.exit(f"could not parse `bench walk` output:\n{out}")
    ml = LOOP_RE.search(out)
    mf = FALL_RE.search(out)
    # Required, not optional: when this line went missing (a reading bug, not the binary) the
    # table said "?" for our falls instead of failing.
    if not mf:
        sys.exit(f"`bench walk` printed no 'biped standing on zero targets' line:\n{out}")
    steps = int(round(seconds / (cfg["dt_s"] * cfg["substeps"]))) * int(cfg["substeps"])
    return {
        "steps_per_s": float(mp.group(1)),
        "dt_s": float(mp.group(2)),
        "bodies": int(mp.group(3)),
        "mode": mp.group(4),
        "joints": mp.group(5),
        "solver_iterations": int(mp.group(6)),
        "pgs_iterations": int(mp.group(7)),
        # Absent from the line of a biomim before the option: rapier's defaults.
        "stabilization_iterations": int(mp.group(8)) if mp.group(8) else 1,
        "friction_solved": mp.group(9) or "in the stabilization sweep only",
        "real_time_factor": float(mp.group(10)),
        # The time of the fall; None (JSON null) when it stayed up.
        "fell_at_s": float(mf.group(2)) if mf.group(2) else None,
        "cpu_s_until_first_line": cpu,
        "steps_per_cpu_s": steps / cpu if cpu else None,
        "closed_loop_ticks_per_s": float(ml.group(1)) if ml else None,
        "first_line": first.strip(),
    }


# ----------------------------------------------------------------------------------------------
# Main
# ----------------------------------------------------------------------------------------------


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--biomim", type=Path, default=Path(os.environ.get("BIOMIM_BIN", DEFAULT_BIN)))
    # 120 s, not 20 (before session 11): 20 s is 8,000 steps, about 0.2 s of either engine, so one
    # scheduler hiccup moved a measurement by tens of per cent, and the 10 ms clock of
    # /proc/<pid>/stat counted biomim's CPU time in 5 % steps (the median of two of four runs was
    # exactly 42,105 steps/CPU-s = 8,000 / 0.19 s). 120 s: about 1.1 s a measurement, a round about 10 s.
    ap.add_argument("--seconds", type=float, default=120.0, help="simulated seconds per measurement")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--run-dir", type=Path, default=None,
                    help="GA run folder for `bench walk` (made with a short GA if missing)")
    ap.add_argument("--out", type=Path, default=HERE / "last_results.json")
    ap.add_argument("--write-mjcf", type=Path, default=HERE / "biped.xml",
                    help="where to write the MJCF of the peer (built-in PD) variant, for inspection")
    a = ap.parse_args()
    if not a.biomim.exists():
        sys.exit(f"no biomim binary at {a.biomim} (--biomim)")

    tmp = Path(tempfile.mkdtemp(prefix="bench_mujoco_"))
    try:
        run_dir = ensure_run_dir(a.biomim, a.run_dir, tmp)
        export = export_biped(a.biomim, tmp, run_dir)
        cfg = export["config"]
        if a.write_mjcf:
            a.write_mjcf.write_text(build_mjcf(export, "pd"))
        ref = Sim(export, "pd")
        ours_mass = float(export["total_mass_kg"])
        mj_mass = ref.total_mass()
        ours_pelvis0 = next(b for b in export["bodies"] if b["name"] == "pelvis")["pos"][1]
        mujoco.mj_forward(ref.model, ref.data)
        mj_pelvis0 = ref.pelvis_height()
        geom_dev = geometry_deviation(export, ref)
        mass_dev, mass_dev_body = body_mass_deviation(export, ref)
        # Interleaved repeats (biomim, then every MuJoCo variant × pattern, per round), so that
        # a change in the machine's load during the run hits both sides alike; medians.
        keys = [(v, p) for p in PATTERNS for v in VARIANTS]
        mj_runs: dict = {k: [] for k in keys}
        ours_runs = []
        loads = [os.getloadavg()[0]]
        for rep in range(a.repeats):
            ours_runs.append(run_biomim(a.biomim, run_dir, a.seconds, cfg))
            print(f"  round {rep + 1}: biomim {ours_runs[-1]['steps_per_s']:.0f} steps/s", file=sys.stderr)
            for v, p in keys:
                mj_runs[(v, p)].append(run_mujoco(export, v, p, a.seconds))
                print(f"  round {rep + 1}: mujoco {v:38s} {p:13s} {mj_runs[(v, p)][-1]['steps_per_s']:9.0f} steps/s", file=sys.stderr)
            loads.append(os.getloadavg()[0])
        mj = {}
        for (variant, pattern), runs in mj_runs.items():
            rates = [r["steps_per_s"] for r in runs]
            mj[f"{variant}/{pattern}"] = {
                "variant": variant,
                "pattern": pattern,
                "steps_per_s_median": statistics.median(rates),
                "steps_per_s_runs": rates,
                "steps_per_cpu_s_median": statistics.median(r["steps_per_cpu_s"] for r in runs),
                "real_time_factor_median": statistics.median(r["real_time_factor"] for r in runs),
                "pelvis_height_2s_m": runs[-1]["pelvis_height_2s_m"],
                "pelvis_height_end_m": runs[-1]["pelvis_height_end_m"],
                "finite": all(r["finite"] for r in runs),
                "mean_contacts_per_tick": runs[-1]["mean_contacts_per_tick"],
                "falls_per_run": [r["falls"] for r in runs],
                "warnings": runs[-1]["warnings"],
            }
        ours_rate = statistics.median(r["steps_per_s"] for r in ours_runs)
        ours_rtf = statistics.median(r["real_time_factor"] for r in ours_runs)
        cpu_rates = [r["steps_per_cpu_s"] for r in ours_runs if r["steps_per_cpu_s"]]
        ours_cpu_rate = statistics.median(cpu_rates) if cpu_rates else None
        loop = [r["closed_loop_ticks_per_s"] for r in ours_runs if r["closed_loop_ticks_per_s"]]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    peer = mj["builtin_pd/standing"]
    ratio = ours_rate / peer["steps_per_s_median"]
    meets = ratio >= 1.0
    ratio_cpu = ours_cpu_rate / peer["steps_per_cpu_s_median"] if ours_cpu_rate else None
    # Per-round pairs too (biomim against the peer of the same round, seconds apart): a change
    # of the machine's load between rounds then cancels out of each pair.
    pairs = [o["steps_per_s"] / m["steps_per_s"] for o, m in zip(ours_runs, mj_runs[("builtin_pd", "standing")])]
    pairs_cpu = [o["steps_per_cpu_s"] / m["steps_per_cpu_s"] for o, m in zip(ours_runs, mj_runs[("builtin_pd", "standing")])
                 if o["steps_per_cpu_s"] and m["steps_per_cpu_s"]]

    print()
    print(f"Equivalent biped, dt {cfg['dt_s']} s, {cfg['substeps']} substeps per control tick, mode {cfg['mode']}, "
          f"{a.seconds:g} s simulated per run, median of {a.repeats}")
    o = _options(ref.model)
    print(f"MuJoCo {mujoco.__version__}: {o['integrator']}, {o['solver']}, {o['cone']}, {o['iterations']} iterations, "
          f"tolerance {o['tolerance']:g} (all defaults but the integrator); biomim = rapier3d via `biomim bench walk`, "
          f"{ours_runs[0]['joints']} joints, {ours_runs[0]['solver_iterations']} solver iterations × "
          f"{ours_runs[0]['pgs_iterations']} PGS sweeps, {ours_runs[0]['stabilization_iterations']} stabilization "
          f"sweep(s), friction solved {ours_runs[0]['friction_solved']} (the run folder's biped)")
    print(f"load average during the run: {min(loads):.2f}..{max(loads):.2f} on {os.cpu_count()} CPUs")
    if max(loads) > 0.75 * (os.cpu_count() or 1):
        print("WARNING: the machine was busy during the run (other processes competing for the CPUs): the absolute "
              "figures are depressed and noisy; the interleaved rounds keep the ratio roughly fair, but re-run on an idle "
              "machine for figures to quote.")
    print()
    hdr = (f"| {'simulator / variant':60s} | {'pattern':12s} | {'steps/s':>9s} | {'real-time':>9s} | "
           f"{'biomim/this':>11s} | {'steps/CPU-s':>11s} | {'biomim/this':>11s} | {'falls/run':>9s} | {'contacts':>8s} |")
    falls = [r["fell_at_s"] for r in ours_runs if r["fell_at_s"] is not None]
    if not falls:
        ours_falls, ours_falls_note = "0", "it stayed up in every round"
    else:
        first = min(falls)
        ours_falls, ours_falls_note = "1", f"it fell at {first:.1f} s of the {a.seconds:g} s and lay there for the rest"
    print(hdr)
    print("|" + "|".join("-" * (len(c)) for c in hdr.split("|")[1:-1]) + "|")
    print(f"| {'biomim (rapier3d), PD every substep in Rust [bench walk]':60s} | {'standing':12s} | {ours_rate:9.0f} | "
          f"{ours_rtf:8.1f}x | {1.0:11.3f} | {_num(ours_cpu_rate):>11s} | {1.0:11.3f} | {ours_falls:>9s} | {'':>8s} |")
    labels = {k: v[1] for k, v in VARIANTS.items()}
    for key, r in mj.items():
        nf = statistics.median(r["falls_per_run"])
        print(f"| {labels[r['variant']]:60s} | {r['pattern']:12s} | {r['steps_per_s_median']:9.0f} | "
              f"{r['real_time_factor_median']:8.1f}x | {ours_rate / r['steps_per_s_median']:11.3f} | "
              f"{_num(r['steps_per_cpu_s_median']):>11s} | {_ratio(ours_cpu_rate, r['steps_per_cpu_s_median']):>11s} | "
              f"{nf:9g} | {r['mean_contacts_per_tick']:8.1f} |")
    print(f"(steps/s: wall clock, the figure `bench walk` prints; steps/CPU-s: per second of the process' own CPU "
          f"time, less sensitive to other load (biomim's read from /proc when its physics line appears). falls/run: "
          f"trials that fell below {FALL_M} m pelvis height and restarted; contacts: mean MuJoCo contacts per control "
          f"tick. biomim's standing biped is not restarted: {ours_falls_note}.)")
    print()
    if loop:
        print(f"(biomim closed loop in-process, CPG + physics walking trials: {statistics.median(loop):.0f} control ticks/s "
              f"= {statistics.median(loop) * cfg['substeps']:.0f} physics steps/s)")
    print()
    mass_ok = abs(mj_mass - ours_mass) <= 0.01 * ours_mass
    h2 = peer["pelvis_height_2s_m"]
    ours_h2 = export.get("standing_pelvis_height_2s_m")
    ours_h_ref = ours_h2 if ours_h2 is not None else ours_pelvis0
    height_ok = h2 is not None and abs(h2 - ours_h_ref) <= 0.02
    print("Equivalence checks:")
    print(f"  total mass: biomim {ours_mass:.3f} kg, MuJoCo {mj_mass:.3f} kg "
          f"({100 * (mj_mass - ours_mass) / ours_mass:+.3f} %): {'OK' if mass_ok else 'FAIL'} (within 1 %)")
    print(f"  every body's mass against rapier's: max deviation {1000 * mass_dev:.3f} g ({mass_dev_body or '-'}): "
          f"{'OK' if mass_dev < 1e-3 else 'FAIL'} (within 1 g)")
    print(f"  initial pelvis height: biomim {ours_pelvis0:.4f} m, MuJoCo {mj_pelvis0:.4f} m")
    print(f"  initial pose, every body's centre against the export: max deviation {1000 * geom_dev:.3f} mm "
          f"({'OK' if geom_dev < 1e-3 else 'FAIL'}, within 1 mm)")
    what = "biomim after 2 s" if ours_h2 is not None else "biomim initial (ours sinks a few mm when settling)"
    print(f"  standing pelvis height after 2 s: MuJoCo {h2:.4f} m vs {what} {ours_h_ref:.4f} m "
          f"(diff {100 * (h2 - ours_h_ref):+.2f} cm): {'OK' if height_ok else 'FAIL'} (within 2 cm)")
    wl = mj["builtin_pd/walking_like"]
    print(f"  walking-like pattern (MuJoCo, built-in PD): {statistics.median(wl['falls_per_run']):g} falls per "
          f"{a.seconds:g} s run (an open-loop pattern with no balance control; restarted after each)")
    bad = [k for k, r in mj.items() if not r["finite"] or r["warnings"]]
    if bad:
        print(f"  MuJoCo warnings or non-finite state in: {', '.join(bad)} -> {[mj[k]['warnings'] for k in bad]}")
    print()
    verdict = "MEETS" if meets else "DOES NOT MEET"
    print(f"Verdict: biomim {verdict} the goal 'at least MuJoCo's rate': {ours_rate:.0f} vs {peer['steps_per_s_median']:.0f} "
          f"steps/s standing (like-for-like: targets per control tick, PD law every physics step inside the engine), "
          f"ratio {ratio:.3f} (wall clock)" + (f"; by CPU time {ours_cpu_rate:.0f} vs {peer['steps_per_cpu_s_median']:.0f}, "
                                                f"ratio {ratio_cpu:.3f}." if ratio_cpu else "."))
    print(f"Per-round pairs (biomim / peer of the same round): median {statistics.median(pairs):.3f} "
          f"(range {min(pairs):.3f}-{max(pairs):.3f}; {sum(p >= 1.0 for p in pairs)} of {len(pairs)} rounds at least 1)"
          + (f"; by CPU time median {statistics.median(pairs_cpu):.3f} ({min(pairs_cpu):.3f}-{max(pairs_cpu):.3f}; "
             f"{sum(p >= 1.0 for p in pairs_cpu)} of {len(pairs_cpu)} at least 1)." if pairs_cpu else "."))

    result = {
        "command": " ".join([Path(sys.argv[0]).name] + sys.argv[1:]),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpus": os.cpu_count(), "processor": _cpu_name()},
        "mujoco_version": mujoco.__version__,
        "numpy_version": np.__version__,
        "load_average_1min": loads,
        "seconds_simulated": a.seconds,
        "repeats": a.repeats,
        "config": cfg,
        "mujoco_options": o,
        "biomim": {"steps_per_s_median": ours_rate, "steps_per_cpu_s_median": ours_cpu_rate,
                   "real_time_factor_median": ours_rtf, "runs": ours_runs},
        "mujoco": mj,
        "ratio_biomim_over_mujoco_peer": ratio,
        "ratio_biomim_over_mujoco_peer_cpu_time": ratio_cpu,
        "meets_goal": meets,
        "pair_ratios": pairs,
        "pair_ratios_cpu_time": pairs_cpu,
        "checks": {
            "total_mass_biomim_kg": ours_mass,
            "total_mass_mujoco_kg": mj_mass,
            "mass_within_1pct": mass_ok,
            "pelvis_initial_biomim_m": ours_pelvis0,
            "pelvis_initial_mujoco_m": mj_pelvis0,
            "initial_pose_max_deviation_m": geom_dev,
            "body_mass_max_deviation_kg": mass_dev,
            "body_mass_max_deviation_body": mass_dev_body,
            "pelvis_2s_mujoco_m": h2,
            "pelvis_reference_biomim_m": ours_h_ref,
            "pelvis_reference_is": "after 2 s" if ours_h2 is not None else "initial",
            "pelvis_within_2cm": height_ok,
        },
    }
    # allow_nan=False: the file stays JSON that strict readers (jq, serde_json) accept.
    a.out.write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    print(f"wrote {a.out}")
    return 0


def _num(x) -> str:
    return f"{x:.0f}" if x else "-"


def _ratio(a, b) -> str:
    return f"{a / b:.3f}" if a and b else "-"


def geometry_deviation(export: dict, sim: Sim) -> float:
    """Largest distance between an exported body's position (rapier body origin: the shape's centre,
    the ankle for a foot) and the matching point of the MJCF model at the initial pose."""
    m, d = sim.model, sim.data
    worst = 0.0
    for b in export["bodies"]:
        name = b["name"]
        p = d.xpos[m.body(name).id] if name.startswith("foot_") else d.geom_xpos[m.geom(name).id]
        worst = max(worst, float(np.linalg.norm(np.asarray(b["pos"], dtype=float) - p)))
    return worst


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _options(m) -> dict:
    o = m.opt
    return {
        "timestep": float(o.timestep),
        "integrator": mujoco.mjtIntegrator(o.integrator).name,
        "solver": mujoco.mjtSolver(o.solver).name,
        "cone": mujoco.mjtCone(o.cone).name,
        "iterations": int(o.iterations),
        "tolerance": float(o.tolerance),
        "ls_iterations": int(o.ls_iterations),
        "noslip_iterations": int(o.noslip_iterations),
        "gravity": [float(x) for x in o.gravity],
    }


if __name__ == "__main__":
    sys.exit(main())
