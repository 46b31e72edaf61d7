//! Touch feedback entrains the CPG to contact timing (paper section I.B: the CPG "can adapt to
//! external signals from the sensory system"; Taga 1991): a periodic foot load at a period other
//! than the network's own pulls the hip oscillator's period to it; without feedback it keeps its
//! own.

use biomim_cpg::biped::{osc_slot, BETA, GAIN, SLOT_COUNT, TAU_U, TAU_V, W_EF, W_FE};
use biomim_cpg::controller::{CpgController, Feedback, Sensors};
use biomim_protocol::ga::{EvalSettings, Structure};

const SETTINGS: EvalSettings = EvalSettings { dt_s: 0.01, transient_s: 3.0, cycles: 2, u0: 1.0, tau_min_s: 0.02, tau_scale_s: 0.2 };

/// Nine uncoupled Taga oscillators (τ = 0.05 s, T = 0.6 s, β = 2.5, a = 2): free period ≈ 1.13 s.
fn params() -> Vec<f64> {
    let mut p = vec![0.0; SLOT_COUNT];
    for k in 0..9 {
        p[osc_slot(k, TAU_U)] = (0.05 - 0.02) / 0.2;
        p[osc_slot(k, TAU_V)] = (0.6 - 0.02) / 0.2;
        p[osc_slot(k, BETA)] = 2.5;
        p[osc_slot(k, W_EF)] = 2.0;
        p[osc_slot(k, W_FE)] = 2.0;
        p[osc_slot(k, GAIN)] = 0.5;
    }
    p
}

/// Mean period of the right hip's target over the last 15 s of 40 s, with the right foot loaded
/// 60 % of every `load_period`.
fn hip_period(feedback: bool, load_period: f64) -> f64 {
    let s = Structure::PAPER;
    let fb = Feedback { enabled: feedback, hip: 0.8, knee: 0.0, ankle: 0.0, trunk: 0.0, posture: 0.0, amplitude: 1.0, ..Feedback::default() };
    let mut c = CpgController::new(&params(), &s, &SETTINGS, fb).unwrap();
    let dt = SETTINGS.dt_s;
    let mut prev = 0.0;
    let mut ups = Vec::new();
    for k in 0..4000 {
        let t = k as f64 * dt;
        let load = if (t / load_period).fract() < 0.6 { 1.0 } else { 0.0 };
        let out = c.tick(&Sensors { load: [load, 0.0], trunk_pitch: 0.0, ..Default::default() }).unwrap();
        let y = out[0];
        if t > 25.0 && prev < 0.0 && y >= 0.0 {
            ups.push(t);
        }
        prev = y;
    }
    assert!(ups.len() >= 5, "hip stopped oscillating: {ups:?}");
    (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64
}

#[test]
fn contact_timing_entrains_the_hip() {
    let free = hip_period(false, 0.95);
    let driven = hip_period(true, 0.95);
    assert!((free - 1.126).abs() < 0.05, "free period {free}");
    assert!((driven - 0.95).abs() < 0.01, "with feedback the hip should lock to the 0.95 s contact period, got {driven}");
    // Slower contacts: the rhythm follows them too.
    let slow = hip_period(true, 1.3);
    assert!((slow - 1.3).abs() < 0.015, "with feedback at 1.3 s: {slow}");
}

#[test]
fn non_finite_sensors_are_errors() {
    let s = Structure::PAPER;
    let mut c = CpgController::new(&params(), &s, &SETTINGS, Feedback::default()).unwrap();
    assert!(c.tick(&Sensors { load: [f64::NAN, 0.0], trunk_pitch: 0.0, ..Default::default() }).is_err());
    assert!(c.tick(&Sensors { load: [0.0, 0.0], trunk_pitch: f64::INFINITY, ..Default::default() }).is_err());
}

/// The balance layer (torso servo, foot placement) acts in the right direction, and stays on when
/// the touch feed is off: a trunk pitched forward over a loaded right leg makes the right hip's
/// target extend below its measured angle, and the unloaded left hip flexes more the further the
/// pelvis is ahead of the stance ankle.
#[test]
fn balance_holds_the_trunk_and_places_the_swing_foot() {
    let s = Structure::PAPER;
    let targets = |enabled: bool, pitch: f64, ahead: f64| {
        let fb = Feedback { enabled, torso: 2.0, place_d: 0.5, ..Feedback::default() };
        let mut c = CpgController::new(&params(), &s, &SETTINGS, fb).unwrap();
        c.tick(&Sensors { load: [1.0, 0.0], trunk_pitch: pitch, forward_speed: 1.0, ahead: [ahead, 0.0], hip_angles: [0.2, -0.1], ..Default::default() }).unwrap()
    };
    for enabled in [true, false] {
        let upright = targets(enabled, 0.0, 0.0);
        let leaning = targets(enabled, 0.1, 0.0);
        // Right leg carries all the load: its hip's target is the measured 0.2 − 2·pitch.
        assert!((upright[0] - 0.2).abs() < 1e-12, "feedback {enabled}: {}", upright[0]);
        assert!((leaning[0] - (0.2 - 2.0 * 0.1)).abs() < 1e-12, "feedback {enabled}: {}", leaning[0]);
        // Left leg swings: 0.5 rad per m the pelvis is ahead of the right (stance) ankle.
        let ahead = targets(enabled, 0.0, 0.2);
        assert!((ahead[3] - upright[3] - 0.5 * 0.2).abs() < 1e-12, "feedback {enabled}: {} vs {}", ahead[3], upright[3]);
    }
}

/// The coronal balance (free mode) acts in the right direction: with the right leg loaded and
/// the pelvis rolled left side down, the right hip's ab/adduction target rises above its measured
/// angle by roll gain × roll (its servo rolls the pelvis back level over the stance foot); the
/// unloaded left leg is held vertical in the world (its target +roll) and abducts further the more the pelvis has moved toward its side since the start.
#[test]
fn coronal_balance_levels_the_pelvis_and_places_the_foot_sideways() {
    let s = Structure::PAPER;
    let fb = Feedback { roll: 1.5, place_lat_d: 2.0, place_lat_v: 0.0, ..Feedback::default() };
    let run = |roll: f64, lateral_left: f64| {
        let mut c = CpgController::new(&params(), &s, &SETTINGS, fb).unwrap();
        // First tick: the lateral zero (both feet under the hips).
        c.tick(&Sensors { load: [1.0, 0.0], lateral: [0.1, 0.1], ..Default::default() }).unwrap();
        c.tick(&Sensors { load: [1.0, 0.0], roll, abduction: [0.05, 0.0], lateral: [0.1, 0.1 + lateral_left], ..Default::default() }).unwrap();
        c.abduction()
    };
    let level = run(0.0, 0.0);
    let rolled = run(0.1, 0.0);
    // Stance (right, all the load): measured 0.05 + 1.5 · roll (no damping: posture_rate 0).
    assert!((level[0] - 0.05).abs() < 1e-12, "{level:?}");
    assert!((rolled[0] - (0.05 + 1.5 * 0.1)).abs() < 1e-12, "{rolled:?}");
    // Swing (left): +roll keeps it vertical; 2 rad/m of lateral shift toward the left on top.
    assert!((rolled[1] - 0.1).abs() < 1e-12, "{rolled:?}");
    let shifted = run(0.0, 0.03);
    assert!((shifted[1] - 2.0 * 0.03).abs() < 1e-12, "{shifted:?}");
    // Off (roll gain 0): no ab/adduction at all, whatever the sensors say.
    let mut c = CpgController::new(&params(), &s, &SETTINGS, Feedback { roll: 0.0, ..fb }).unwrap();
    c.tick(&Sensors { load: [1.0, 0.0], roll: 0.2, lateral: [0.3, 0.0], ..Default::default() }).unwrap();
    assert_eq!(c.abduction(), [0.0; 2]);
}

/// The heading servo (free mode with hip rotation; controller docs) turns the right way and
/// holds the planted foot's heading: with the right leg loaded and its foot planted 0.2 rad to
/// the right of the line (heading +0.2, hip rotation 0), the right hip's target turns the pelvis
/// k_ψ of the way back (−s_r·k_ψ·0.2 relative to the foot) and stays there while the foot slips
/// round under it (the measured rotation moves, the target does not); the unloaded left foot
/// is aimed at the wanted heading; off the line the wanted heading steers back (at most 0.3
/// rad); k_ψ = 0 leaves both targets at 0.
#[test]
fn the_heading_servo_turns_back_to_the_line_and_holds_the_planted_heading() {
    let s = Structure::PAPER;
    let fb = Feedback { yaw: 0.5, yaw_rate: 0.0, steer: 0.2, ..Feedback::default() };
    let mut c = CpgController::new(&params(), &s, &SETTINGS, fb).unwrap();
    let planted = Sensors { load: [1.0, 0.0], heading: 0.2, rotation: [0.0, 0.0], ..Default::default() };
    c.tick(&planted).unwrap();
    let [r, l] = c.rotation();
    // Stance, right (s_r = +1): r* = s_r·(φ − goal) with goal = φ + 0.5·(0 − φ): 0.5·0.2.
    assert!((r - 0.1).abs() < 1e-12, "{r}");
    // Swing, left (s_l = −1): s_l·k_ψ·(ψ* − ψ) = −1 · 0.5 · (0 − 0.2).
    assert!((l - 0.1).abs() < 1e-12, "{l}");
    // The right foot slips 0.3 rad round with the pelvis (rotation unchanged, heading 0.5): the
    // planted heading is kept, so is the target.
    c.tick(&Sensors { heading: 0.5, ..planted }).unwrap();
    assert!((c.rotation()[0] - 0.1).abs() < 1e-12, "{:?}", c.rotation());
    // Lifted and planted again there: a new latch, 0.5 · 0.5.
    c.tick(&Sensors { load: [0.0, 1.0], heading: 0.5, ..planted }).unwrap();
    c.tick(&Sensors { heading: 0.5, ..planted }).unwrap();
    assert!((c.rotation()[0] - 0.25).abs() < 1e-12, "{:?}", c.rotation());
    // 1 m left of the line (+Z) the wanted heading is 0.2 rad (toward −Z); 3 m: capped at 0.3.
    for (z, wanted) in [(1.0, 0.2), (3.0, biomim_cpg::controller::MAX_STEER_RAD)] {
        let mut c = CpgController::new(&params(), &s, &SETTINGS, fb).unwrap();
        c.tick(&Sensors { load: [1.0, 0.0], sideways: z, ..Default::default() }).unwrap();
        // Stance right at heading 0: 0.5 of the way to `wanted`, so −0.5·wanted of rotation
        // (s_r = +1: the pelvis turns toward +heading when the right hip rotates inward).
        assert!((c.rotation()[0] + 0.5 * wanted).abs() < 1e-12, "z {z}: {:?}", c.rotation());
    }
    let mut off = CpgController::new(&params(), &s, &SETTINGS, Feedback { yaw: 0.0, ..fb }).unwrap();
    off.tick(&Sensors { load: [1.0, 0.0], heading: 0.4, sideways: 2.0, ..Default::default() }).unwrap();
    assert_eq!(off.rotation(), [0.0; 2]);
    // A NaN heading is refused by name.
    let e = c.tick(&Sensors { heading: f64::NAN, ..planted }).err().expect("refused").to_string();
    assert!(e.contains("heading"), "{e}");
}

/// The waist hinges get the oscillating part of the pattern only (controller docs: Waist): the
/// targets centre on 0 even where the oscillator pair is asymmetric, so that y_e − y_f does
/// not average 0 and θ does not centre on `offset`.
#[test]
fn waist_targets_centre_on_zero() {
    let mut p = params();
    let rotation = biomim_cpg::biped::WAIST[2];
    // An asymmetric pair: the extensor excites itself, the flexor does not (eq. (1)'s w_ee, w_ff).
    p[osc_slot(rotation, biomim_cpg::biped::W_EE)] = 1.5;
    p[osc_slot(rotation, biomim_cpg::biped::OFFSET)] = 0.3;
    let s = Structure { self_recurrent: true, ..Structure::PAPER };
    let fb = Feedback { enabled: false, amplitude: 1.0, ..Feedback::default() };
    let mut c = CpgController::new(&p, &s, &SETTINGS, fb).unwrap();
    c.warm_up(3.0);
    let (mut lo, mut hi, mut raw_lo, mut raw_hi) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for _ in 0..1000 {
        let t = c.tick(&Sensors::default()).unwrap()[rotation];
        let theta = c.cpg.angle(rotation);
        lo = lo.min(t);
        hi = hi.max(t);
        raw_lo = raw_lo.min(theta - 0.3);
        raw_hi = raw_hi.max(theta - 0.3);
    }
    let (centre, raw_centre) = (0.5 * (lo + hi), 0.5 * (raw_lo + raw_hi));
    assert!(hi - lo > 0.1, "the waist rotation oscillates: {lo}..{hi}");
    assert!(raw_centre.abs() > 0.1 * (raw_hi - raw_lo), "the pair is asymmetric: θ − offset spans {raw_lo}..{raw_hi}");
    assert!(centre.abs() < 0.02 * (hi - lo), "targets {lo}..{hi} centre on {centre}, not 0");
}

/// The slope lean (controller docs, "Slope"): walking down a 6° slope in steps of 0.55 m, the
/// right foot carrying the body first, the torso servo holds the lean less k_γ·6° once a foot
/// has strided from a foothold that was not its first (the left foot's third, step 5); before
/// it, on the flat, or with k_γ = 0, the targets are those without it, bit for bit.
#[test]
fn the_slope_lean_holds_the_trunk_further_back_going_downhill() {
    let s = Structure::PAPER;
    let fb = Feedback { torso: 2.0, lean: 0.1, slope_lean: 1.0, ..Feedback::default() };
    let down = -6f64.to_radians();
    // Ten steps of 50 ticks: the stance foot carries the body (its hip's target is then the
    // torso servo's alone) on its foothold, the other swings (no load) from where it was put.
    let walk = |fb: Feedback, slope: f64| {
        let mut c = CpgController::new(&params(), &s, &SETTINGS, fb).unwrap();
        let mut ankles = [[0.0; 3]; 2];
        let mut stance_hip = Vec::new();
        for step in 0..10 {
            let leg = step % 2;
            let x = 0.55 * step as f64;
            ankles[leg] = [x, x * slope.tan(), 0.0];
            let mut load = [0.0; 2];
            load[leg] = 1.0;
            let sensed = Sensors { load, trunk_pitch: 0.1, forward_speed: 1.0, hip_angles: [0.2, 0.2], ankles, ..Default::default() };
            for _ in 0..50 {
                stance_hip.push(c.tick(&sensed).unwrap()[3 * leg]);
            }
        }
        stance_hip
    };
    let without = walk(Feedback { slope_lean: 0.0, ..fb }, down);
    let with = walk(fb, down);
    // The right foot's start is no foothold (it never swung to it); the left's footholds at
    // steps 1 and 3 are its first and second: no slope before step 5.
    assert_eq!(with[..250], without[..250]);
    // From step 5 on: 6° less lean, under a servo of 2 rad/rad 2 · 6° less stance-hip flexion.
    for (n, (w, wo)) in with.iter().zip(&without).enumerate().skip(250) {
        assert!((w - wo - 2.0 * down).abs() < 1e-9, "tick {n}: hip target {w}, without the slope lean {wo}");
    }
    // Uphill, the other way.
    let up = walk(fb, -down);
    assert!((up[499] - walk(Feedback { slope_lean: 0.0, ..fb }, -down)[499] + 2.0 * down).abs() < 1e-9);
    // On the flat: no change at all.
    assert_eq!(walk(fb, 0.0), walk(Feedback { slope_lean: 0.0, ..fb }, 0.0));
}

/// The stance feed's two rules (`Feedback::stance_feed`): Taga's feeds the loaded leg's knee and
/// ankle toward extension (less knee flexion, plantarflexion) whatever the other foot does; the
/// phased rule does so only in double support, and in single support feeds the knee toward
/// extension and the ankle toward dorsiflexion; the hip is fed toward extension under both.
/// Measured as the right leg's targets 0.2 s after a load steps on, against the same controller
/// without the touch feed.
#[test]
fn the_phased_stance_feed_dorsiflexes_the_ankle_in_single_support_and_flexes_the_knee_in_double() {
    use biomim_protocol::ga::StanceFeed;
    let s = Structure::PAPER;
    let targets = |enabled: bool, rule: StanceFeed, load: [f64; 2]| {
        let fb = Feedback { enabled, hip: 0.8, knee: 0.8, ankle: 0.8, trunk: 0.0, stance_feed: rule, ..Feedback::default() };
        let mut c = CpgController::new(&params(), &s, &SETTINGS, fb).unwrap();
        let mut out = [0.0; 9];
        for _ in 0..20 {
            out = c.tick(&Sensors { load, ..Default::default() }).unwrap();
        }
        out
    };
    // (hip, knee, ankle) of the right leg, fed less unfed: the sign of each change.
    let change = |rule: StanceFeed, load: [f64; 2]| {
        let (fed, free) = (targets(true, rule, load), targets(false, rule, load));
        [0, 1, 2].map(|k| {
            let d = fed[k] - free[k];
            assert!(d.abs() > 1e-3, "{rule:?} {load:?}: joint {k} barely moved ({d})");
            d.signum()
        })
    };
    let (single, double) = ([1.0, 0.0], [1.0, 1.0]);
    assert_eq!(change(StanceFeed::Extend, single), [-1.0, -1.0, -1.0], "Taga's: every loaded joint toward extension");
    assert_eq!(change(StanceFeed::Extend, double), [-1.0, -1.0, -1.0]);
    assert_eq!(change(StanceFeed::Phased, single), [-1.0, -1.0, 1.0], "single support: knee extends, ankle dorsiflexes");
    assert_eq!(change(StanceFeed::Phased, double), [-1.0, 1.0, -1.0], "double support: knee flexes, ankle plantarflexes");
    assert_eq!(change(StanceFeed::PhasedKnee, single), [-1.0, -1.0, -1.0], "the knee phased alone: the ankle as Taga's");
    assert_eq!(change(StanceFeed::PhasedKnee, double), [-1.0, 1.0, -1.0]);
    // Halfway (the other foot carrying a quarter of the body) the knee's and ankle's feed is 0.
    let half = targets(true, StanceFeed::Phased, [1.0, 0.25]);
    let free = targets(false, StanceFeed::Phased, [1.0, 0.25]);
    assert!(half[0] < free[0] - 1e-3, "the hip is still fed");
    assert_eq!((half[1], half[2]), (free[1], free[2]), "d = 1/2: no knee or ankle feed");
    // The unloaded left leg gets no feed under either rule.
    assert_eq!(targets(true, StanceFeed::Phased, single)[3..6], targets(false, StanceFeed::Phased, single)[3..6]);
}

/// A controller under `rule` with no feed, warmed up 3 s, the joints `shift` put half a cycle
/// off (extensor and flexor swapped): the phase-reset tests' subjects.
fn shifted_controller(rule: biomim_protocol::ga::PhaseReset, s: &Structure, shift: &[usize]) -> CpgController {
    let fb = Feedback { hip: 0.0, knee: 0.0, ankle: 0.0, trunk: 0.0, phase_reset: rule, ..Feedback::default() };
    let mut c = CpgController::new(&params(), s, &SETTINGS, fb).unwrap();
    c.warm_up(3.0);
    let (mut u, mut v) = (c.cpg.net.u().to_vec(), c.cpg.net.v().to_vec());
    for &k in shift {
        u.swap(2 * k, 2 * k + 1);
        v.swap(2 * k, 2 * k + 1);
    }
    c.cpg.net.set_state(&u, &v);
    c
}

/// The phase reset (controller docs, "Phase reset"): at a leg's touchdown its knee and ankle
/// oscillators are set to their state in the network's own rhythm at the hip's phase. Two
/// controllers share the hips' state (these oscillators are uncoupled, so the knees and ankles
/// do not reach the hips) and differ in the right knee's, right ankle's and left knee's, set
/// half a cycle off in the second. At the right foot's touchdown the second's right knee and
/// ankle take the first's state exactly (the same hip, so the same recorded tick), the left
/// knee keeps its own; the first, on its own rhythm already, moves by no more than a tick's
/// worth. `touchdown_knee` leaves the ankle, `toe_off` waits for the foot to leave the ground,
/// and without a reset, or with no event, the targets are the ones without the option, bit for
/// bit.
/// The neurons of joint k, (u, v) of its extensor and flexor.
fn state(c: &CpgController, k: usize) -> [f64; 4] {
    [c.cpg.net.u()[2 * k], c.cpg.net.u()[2 * k + 1], c.cpg.net.v()[2 * k], c.cpg.net.v()[2 * k + 1]]
}

#[test]
fn the_phase_reset_sets_the_knee_and_ankle_back_in_step_with_the_hip() {
    use biomim_protocol::ga::PhaseReset;
    let s = Structure::PAPER;
    let (knee_r, ankle_r, knee_l) = (1usize, 2usize, 4usize);
    let controller = |rule: PhaseReset| {
        let fb = Feedback { hip: 0.0, knee: 0.0, ankle: 0.0, trunk: 0.0, phase_reset: rule, ..Feedback::default() };
        let mut c = CpgController::new(&params(), &s, &SETTINGS, fb).unwrap();
        c.warm_up(3.0);
        c
    };
    let shifted = |c: &mut CpgController| {
        let (mut u, mut v) = (c.cpg.net.u().to_vec(), c.cpg.net.v().to_vec());
        for k in [knee_r, ankle_r, knee_l] {
            // Extensor and flexor swapped: the pair half a cycle on.
            u.swap(2 * k, 2 * k + 1);
            v.swap(2 * k, 2 * k + 1);
        }
        c.cpg.net.set_state(&u, &v);
    };
    // Both feet loaded for 1 s, the right one off the ground for 0.2 s, then down again.
    let load = |i: usize| if (100..120).contains(&i) { [0.0, 1.0] } else { [1.0, 1.0] };
    let walk = |c: &mut CpgController, ticks: std::ops::Range<usize>| {
        for i in ticks {
            c.tick(&Sensors { load: load(i), ..Default::default() }).unwrap();
        }
    };
    let (mut a, mut b) = (controller(PhaseReset::Touchdown), controller(PhaseReset::Touchdown));
    shifted(&mut b);
    walk(&mut a, 0..120);
    walk(&mut b, 0..120);
    assert_eq!(state(&a, 0), state(&b, 0), "the hips share their state");
    assert_ne!(state(&a, knee_r), state(&b, knee_r));
    walk(&mut a, 120..121);
    walk(&mut b, 120..121);
    assert_eq!((a.resets(), b.resets()), ([1, 0], [1, 0]), "one touchdown, the right foot's");
    assert_eq!((state(&a, knee_r), state(&a, ankle_r)), (state(&b, knee_r), state(&b, ankle_r)), "the right knee and ankle reset alike");
    assert_ne!(state(&a, knee_l), state(&b, knee_l), "the left knee is not reset");
    // A knee already on its own rhythm (the first controller's) moves by about a tick's change
    // at most, at touchdowns spread over a whole cycle (1.13 s): the phase read off the hip is
    // the one the knee is at.
    let mut free = controller(PhaseReset::None);
    let mut tick_change = 0.0f64;
    for _ in 0..200 {
        let before = state(&free, knee_r);
        free.tick(&Sensors { load: [1.0, 1.0], ..Default::default() }).unwrap();
        tick_change = state(&free, knee_r).iter().zip(before).fold(tick_change, |m, (x, y)| m.max((x - y).abs()));
    }
    for d in 0..12 {
        let down = 120 + 10 * d;
        let load = |i: usize| if (down - 20..down).contains(&i) { [0.0, 1.0] } else { [1.0, 1.0] };
        let (mut reset, mut unreset) = (controller(PhaseReset::Touchdown), controller(PhaseReset::None));
        for i in 0..=down {
            let sensors = Sensors { load: load(i), ..Default::default() };
            reset.tick(&sensors).unwrap();
            unreset.tick(&sensors).unwrap();
        }
        assert_eq!(reset.resets(), [1, 0]);
        let moved = state(&reset, knee_r).iter().zip(state(&unreset, knee_r)).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(moved <= 1.5 * tick_change, "touchdown at tick {down}: the reset moved an in-step knee's state by {moved} (a tick's change: up to {tick_change})");
    }
    // The knee alone: the ankle keeps its state.
    let mut k = controller(PhaseReset::TouchdownKnee);
    shifted(&mut k);
    walk(&mut k, 0..121);
    assert_eq!(state(&k, knee_r), state(&a, knee_r));
    assert_ne!(state(&k, ankle_r), state(&a, ankle_r), "touchdown_knee leaves the ankle");
    // At toe-off: not at touchdown, but when the loaded foot leaves the ground.
    let mut t = controller(PhaseReset::ToeOff);
    shifted(&mut t);
    walk(&mut t, 0..99);
    assert_eq!(t.resets(), [0, 0]);
    walk(&mut t, 99..101);
    assert_eq!(t.resets(), [1, 0], "the right foot's toe-off");
    walk(&mut t, 101..200);
    assert_eq!(t.resets(), [1, 0], "and not its touchdown");
    // No reset: the shifted knee stays shifted; with no event, the targets are bit for bit.
    let mut n = controller(PhaseReset::None);
    shifted(&mut n);
    walk(&mut n, 0..121);
    assert_eq!(n.resets(), [0, 0]);
    assert_ne!(state(&n, knee_r), state(&a, knee_r));
    let (mut plain, mut reset) = (controller(PhaseReset::None), controller(PhaseReset::Touchdown));
    for _ in 0..300 {
        let sensors = Sensors { load: [1.0, 0.6], trunk_pitch: 0.05, ..Default::default() };
        assert_eq!(plain.tick(&sensors).unwrap(), reset.tick(&sensors).unwrap());
    }
    assert_eq!(reset.resets(), [0, 0]);
}

/// `toe_off_knee_right_hip` (controller docs, "Phase reset"): both legs' phase read off the
/// right hip. Three controllers share every state but the left hip's, set half a cycle off in
/// two of them (extensor and flexor swapped), and the left knee's. At the right foot's toe-off
/// the rule resets the right knee as `toe_off_knee` does, to the same state; at the left's it
/// sets the left knee by the right hip, so the shifted left hip does not move it: it takes the
/// state it takes in the unshifted controller, while `toe_off_knee`, reading the shifted left
/// hip, sets it elsewhere.
#[test]
fn the_right_hip_key_reads_the_left_legs_phase_off_the_right_hip() {
    use biomim_protocol::ga::PhaseReset;
    let s = Structure::PAPER;
    let (knee_r, hip_l, knee_l) = (1usize, 3usize, 4usize);
    let controller = |rule: PhaseReset, shift: &[usize]| shifted_controller(rule, &s, shift);
    let walk = |c: &mut CpgController, load: &dyn Fn(usize) -> [f64; 2], ticks: std::ops::Range<usize>| {
        for i in ticks {
            c.tick(&Sensors { load: load(i), ..Default::default() }).unwrap();
        }
    };
    // The right foot leaves the ground at tick 100: both rules reset the right knee alike.
    let right_off = |i: usize| if i >= 100 { [0.0, 1.0] } else { [1.0, 1.0] };
    let (mut by_right, mut by_own) = (controller(PhaseReset::ToeOffKneeRightHip, &[knee_r]), controller(PhaseReset::ToeOffKnee, &[knee_r]));
    walk(&mut by_right, &right_off, 0..101);
    walk(&mut by_own, &right_off, 0..101);
    assert_eq!((by_right.resets(), by_own.resets()), ([1, 0], [1, 0]));
    assert_eq!(state(&by_right, knee_r), state(&by_own, knee_r), "the right leg's reset is toe_off_knee's");
    // The left foot leaves the ground at tick 100, the left hip half a cycle off in two of them.
    let left_off = |i: usize| if i >= 100 { [1.0, 0.0] } else { [1.0, 1.0] };
    let mut unshifted = controller(PhaseReset::ToeOffKneeRightHip, &[knee_l]);
    let mut by_right = controller(PhaseReset::ToeOffKneeRightHip, &[hip_l, knee_l]);
    let mut by_own = controller(PhaseReset::ToeOffKnee, &[hip_l, knee_l]);
    for c in [&mut unshifted, &mut by_right, &mut by_own] {
        walk(c, &left_off, 0..100);
        assert_eq!(c.resets(), [0, 0]);
    }
    for c in [&mut unshifted, &mut by_right, &mut by_own] {
        walk(c, &left_off, 100..101);
        assert_eq!(c.resets(), [0, 1], "the left foot's toe-off");
    }
    assert_eq!(state(&by_right, 0), state(&unshifted, 0), "the right hips share their state");
    assert_eq!(state(&by_right, knee_l), state(&unshifted, knee_l), "keyed on the right hip, the shifted left hip does not move the left knee's reset");
    let apart = state(&by_own, knee_l).iter().zip(state(&unshifted, knee_l)).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(apart > 0.1, "toe_off_knee reads the shifted left hip and sets the left knee elsewhere (apart by {apart})");
}

/// `toe_off_knee_swing_start` sets a leg's knee at its toe-off to one fixed state of its own
/// rhythm, whatever either hip's state or the knee's own: with the right hip and knee put half a
/// cycle off (extensor and flexor swapped), the right knee's reset is the unshifted controller's,
/// while `toe_off_knee`, reading the shifted right hip, sets it elsewhere; the same for the left
/// leg with the left hip and knee shifted. The two legs' states differ (each its own rhythm's).
#[test]
fn the_swing_start_reset_sets_each_knee_to_a_fixed_phase_of_its_own_rhythm() {
    use biomim_protocol::ga::PhaseReset;
    let s = Structure::PAPER;
    let controller = |rule: PhaseReset, shift: &[usize]| shifted_controller(rule, &s, shift);
    let mut reset_states = Vec::new();
    for (leg, hip, knee) in [(0usize, 0usize, 1usize), (1, 3, 4)] {
        let off = move |i: usize| {
            let mut load = [1.0, 1.0];
            if i >= 100 {
                load[leg] = 0.0;
            }
            load
        };
        let mut unshifted = controller(PhaseReset::ToeOffKneeSwingStart, &[]);
        let mut shifted = controller(PhaseReset::ToeOffKneeSwingStart, &[hip, knee]);
        let mut by_hip = controller(PhaseReset::ToeOffKnee, &[hip, knee]);
        let mut by_hip_unshifted = controller(PhaseReset::ToeOffKnee, &[]);
        for c in [&mut unshifted, &mut shifted, &mut by_hip, &mut by_hip_unshifted] {
            for i in 0..101 {
                c.tick(&Sensors { load: off(i), ..Default::default() }).unwrap();
            }
            let mut want = [0, 0];
            want[leg] = 1;
            assert_eq!(c.resets(), want, "leg {leg}'s toe-off");
        }
        assert_eq!(state(&shifted, knee), state(&unshifted, knee), "leg {leg}: neither the hip's nor the knee's state moves the reset");
        let apart = |a: &CpgController, b: &CpgController| state(a, knee).iter().zip(state(b, knee)).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(apart(&by_hip, &by_hip_unshifted) > 0.1, "leg {leg}: toe_off_knee reads the shifted hip and sets the knee elsewhere");
        reset_states.push(state(&unshifted, knee));
    }
    assert_ne!(reset_states[0], reset_states[1], "each leg's knee is set to its own rhythm's state");
}

/// 4 s of targets after a 3 s warm-up, the right foot loaded every other half second (so that
/// the touch feed acts too: the knees' scale and offset are on the targets, after it).
fn loaded_targets(p: &[f64], fb: Feedback) -> Vec<[f64; 9]> {
    let mut c = CpgController::new(p, &Structure::PAPER, &SETTINGS, fb).unwrap();
    c.warm_up(3.0);
    (0..400).map(|i| c.tick(&Sensors { load: [if (i / 50) % 2 == 0 { 1.0 } else { 0.0 }, 0.3], ..Default::default() }).unwrap()).collect()
}

/// The knees' own amplitude (`Feedback::knee_amplitude`, a step-(vi) gene with `walk.knee_genes`)
/// scales the knee targets' swing about their offset and nothing else: every other joint's
/// target is the same bit for bit, the knees' deviations from the offset × the factor (to
/// rounding).
#[test]
fn the_knee_amplitude_scales_the_knees_swing_alone() {
    use biomim_cpg::biped::{KNEE_L, KNEE_R, OFFSET};
    let mut p = params();
    for k in 0..9 {
        p[osc_slot(k, OFFSET)] = 0.1 * k as f64;
    }
    let run = |knee_amplitude: f64| loaded_targets(&p, Feedback { hip: 0.5, knee: 0.4, amplitude: 0.8, knee_amplitude, ..Feedback::default() });
    let (one, more) = (run(1.0), run(1.7));
    let mut swing = 0.0f64;
    for (a, b) in one.iter().zip(&more) {
        for k in 0..9 {
            if k == KNEE_R || k == KNEE_L {
                let off = 0.1 * k as f64;
                assert!(((b[k] - off) - 1.7 * (a[k] - off)).abs() < 1e-12, "knee {k}: {} against 1.7 × {}", b[k] - off, a[k] - off);
                swing = swing.max((a[k] - off).abs());
            } else {
                assert_eq!(a[k].to_bits(), b[k].to_bits(), "joint {k} moved with the knees' amplitude");
            }
        }
    }
    assert!(swing > 0.05, "the knees swing: {swing}");
}

/// The knees' offset (`Feedback::knee_offset`, `biomim walk --knees A,S,OFFSET_DEG`) adds to both
/// knees' targets and to no other joint's.
#[test]
fn the_knee_offset_adds_to_the_knees_targets_alone() {
    use biomim_cpg::biped::{KNEE_L, KNEE_R};
    let run = |knee_offset: f64| loaded_targets(&params(), Feedback { hip: 0.5, knee: 0.4, knee_offset, ..Feedback::default() });
    let (none, raised) = (run(0.0), run(0.2));
    for (a, b) in none.iter().zip(&raised) {
        for k in 0..9 {
            if k == KNEE_R || k == KNEE_L {
                assert!((b[k] - a[k] - 0.2).abs() < 1e-12, "knee {k}: {} against {}", b[k], a[k]);
            } else {
                assert_eq!(a[k].to_bits(), b[k].to_bits(), "joint {k} moved with the knees' offset");
            }
        }
    }
}
