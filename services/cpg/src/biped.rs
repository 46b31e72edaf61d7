//! The biped CPG network of Fig. 1: one Matsuoka oscillator (extensor and flexor neuron) per
//! joint, for the hips, knees and ankles of both legs (lower body) and the three waist joints
//! (upper body: pelvis tilt, obliquity and rotation in the gait data).
//!
//! # Parameter vector
//! The network is described by a flat vector of [`SLOT_COUNT`] named slots ([`slot_names`]):
//!
//! | per oscillator (9 each) | meaning |
//! |---|---|
//! | `tau_u`, `tau_v` | coded x → T = `tau_min_s + tau_scale_s·|x|` (always > 0; the rule) |
//! | `beta` | coded x → β = |x| (adaptation is a positive gain in eq. (1)) |
//! | `w_ef`, `w_fe` | mutual inhibition: extensor→flexor, flexor→extensor (used as coded) |
//! | `w_ee`, `w_ff` | self-recurrent weights, only with `Structure::self_recurrent` |
//! | `gain`, `offset` | target angle θ = gain·(y_e − y_f) + offset, in rad (not in eq. (1)) |
//!
//! and, for each directed link between two oscillators `from → to`, four weights `ee`, `ef`,
//! `fe`, `ff`: the weight with which `from`'s extensor/flexor inhibits `to`'s extensor/flexor.
//! Links: hip ↔ hip; hip → knee → ankle in each leg (and back with bidirectional legs); the three
//! waist oscillators with each other; each waist oscillator ↔ each hip.
//!
//! The network in use (no self-recurrence, unidirectional legs, all nine joints) has
//! 9·7 + 24·4 = 159 free parameters; with bidirectional legs 175. The paper's network has 271;
//! Fig. 1 is not legible in our copy of the paper, so the exact link set is ours (stated here).
//!
//! All coded values lie in the GA's range [−6.141, 6.141].

use crate::matsuoka::{MatsuokaNetwork, Neuron};
use biomim_protocol::ga::{EvalSettings, LegLinks, Structure};

/// The joints, in oscillator order. Neuron 2k is joint k's extensor, 2k + 1 its flexor.
pub use biomim_protocol::physics::JOINTS;
pub const HIP_R: usize = 0;
pub const KNEE_R: usize = 1;
pub const ANKLE_R: usize = 2;
pub const HIP_L: usize = 3;
pub const KNEE_L: usize = 4;
pub const ANKLE_L: usize = 5;
pub const WAIST: [usize; 3] = [6, 7, 8];

/// Index of a joint by name.
pub fn joint_index(name: &str) -> Option<usize> {
    JOINTS.iter().position(|j| *j == name)
}

/// True for joints of the left leg (started in anti-phase, see [`BipedCpg::reset`]).
pub fn is_left(joint: usize) -> bool {
    (HIP_L..=ANKLE_L).contains(&joint)
}

/// Per-oscillator slots.
pub const OSC_FIELDS: [&str; 9] = ["tau_u", "tau_v", "beta", "w_ef", "w_fe", "w_ee", "w_ff", "gain", "offset"];
pub const TAU_U: usize = 0;
pub const TAU_V: usize = 1;
pub const BETA: usize = 2;
pub const W_EF: usize = 3;
pub const W_FE: usize = 4;
pub const W_EE: usize = 5;
pub const W_FF: usize = 6;
pub const GAIN: usize = 7;
pub const OFFSET: usize = 8;
const OSC_SLOTS: usize = OSC_FIELDS.len();

/// Per-link slots: from's extensor/flexor (first letter) onto to's extensor/flexor (second).
pub const LINK_FIELDS: [&str; 4] = ["ee", "ef", "fe", "ff"];

/// Kinds of link, for deciding which are active in a structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkKind {
    HipHip,
    LegDown,
    LegUp,
    Waist,
    WaistHip,
}

/// Every directed link of the network, `(from, to, kind)`.
pub const LINKS: [(usize, usize, LinkKind); 28] = {
    use LinkKind::*;
    [
        (HIP_R, HIP_L, HipHip),
        (HIP_L, HIP_R, HipHip),
        (HIP_R, KNEE_R, LegDown),
        (KNEE_R, ANKLE_R, LegDown),
        (HIP_L, KNEE_L, LegDown),
        (KNEE_L, ANKLE_L, LegDown),
        (KNEE_R, HIP_R, LegUp),
        (ANKLE_R, KNEE_R, LegUp),
        (KNEE_L, HIP_L, LegUp),
        (ANKLE_L, KNEE_L, LegUp),
        (6, 7, Waist),
        (7, 6, Waist),
        (7, 8, Waist),
        (8, 7, Waist),
        (6, 8, Waist),
        (8, 6, Waist),
        (6, HIP_R, WaistHip),
        (HIP_R, 6, WaistHip),
        (6, HIP_L, WaistHip),
        (HIP_L, 6, WaistHip),
        (7, HIP_R, WaistHip),
        (HIP_R, 7, WaistHip),
        (7, HIP_L, WaistHip),
        (HIP_L, 7, WaistHip),
        (8, HIP_R, WaistHip),
        (HIP_R, 8, WaistHip),
        (8, HIP_L, WaistHip),
        (HIP_L, 8, WaistHip),
    ]
};

/// Length of the full parameter vector.
pub const SLOT_COUNT: usize = JOINTS.len() * OSC_SLOTS + LINKS.len() * 4;

/// Slot of field `f` (one of the `OSC_FIELDS` indices) of oscillator `k`.
pub const fn osc_slot(k: usize, f: usize) -> usize {
    k * OSC_SLOTS + f
}

/// First of the four slots of link `l` (an index into [`LINKS`]).
pub const fn link_slot(l: usize) -> usize {
    JOINTS.len() * OSC_SLOTS + 4 * l
}

/// Index into [`LINKS`] of the directed link `from → to`.
pub fn link_index(from: usize, to: usize) -> Option<usize> {
    LINKS.iter().position(|&(f, t, _)| f == from && t == to)
}

/// Human-readable names of every slot, e.g. `hip_r.tau_u`, `hip_r->knee_r.ef`.
pub fn slot_names() -> Vec<String> {
    let mut v = Vec::with_capacity(SLOT_COUNT);
    for j in JOINTS {
        for f in OSC_FIELDS {
            v.push(format!("{j}.{f}"));
        }
    }
    for (f, t, _) in LINKS {
        for w in LINK_FIELDS {
            v.push(format!("{}->{}.{w}", JOINTS[f], JOINTS[t]));
        }
    }
    v
}

/// Whether a link is part of a structure.
pub fn link_active(kind: LinkKind, s: &Structure) -> bool {
    match kind {
        LinkKind::LegUp => s.leg_links == LegLinks::Bidirectional,
        _ => true,
    }
}

/// The slots that are free parameters of the network restricted to `joints` under `s`.
pub fn active_slots(joints: &[usize], s: &Structure) -> Vec<usize> {
    let mut v = Vec::new();
    for &k in joints {
        for f in 0..OSC_SLOTS {
            if (f == W_EE || f == W_FF) && !s.self_recurrent {
                continue;
            }
            v.push(osc_slot(k, f));
        }
    }
    for (l, &(from, to, kind)) in LINKS.iter().enumerate() {
        if joints.contains(&from) && joints.contains(&to) && link_active(kind, s) {
            v.extend(link_slot(l)..link_slot(l) + 4);
        }
    }
    v.sort_unstable();
    v
}

/// Smallest time constant in integration steps: keeps RK4 inside its stability region
/// (dt/T_u ≤ 0.5 ≪ 2.78).
pub const TAU_MIN_STEPS: f64 = 2.0;

/// A CPG network built for a subset of the joints, with its output map.
#[derive(Debug, Clone)]
pub struct BipedCpg {
    pub net: MatsuokaNetwork,
    /// Network joint index of each local oscillator.
    pub joints: Vec<usize>,
    gain: Vec<f64>,
    offset: Vec<f64>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BipedError {
    #[error("parameter vector has {0} values, the network has {SLOT_COUNT} slots")]
    Length(usize),
    #[error("parameter `{0}` = {1} is not finite")]
    NotFinite(String, f64),
    #[error(transparent)]
    Network(#[from] crate::matsuoka::NetworkError),
}

/// Time constant from a coded value: T = tau_min + tau_scale·|x|, never below TAU_MIN_STEPS·dt.
pub fn time_constant(x: f64, s: &EvalSettings) -> f64 {
    (s.tau_min_s + s.tau_scale_s * x.abs()).max(TAU_MIN_STEPS * s.dt_s)
}

impl BipedCpg {
    /// Builds the network of `joints` from a full parameter vector.
    pub fn new(params: &[f64], joints: &[usize], structure: &Structure, settings: &EvalSettings) -> Result<Self, BipedError> {
        if params.len() != SLOT_COUNT {
            return Err(BipedError::Length(params.len()));
        }
        if let Some(i) = params.iter().position(|x| !x.is_finite()) {
            return Err(BipedError::NotFinite(slot_names()[i].clone(), params[i]));
        }
        let local = |k: usize| joints.iter().position(|&j| j == k);
        let mut neurons = Vec::with_capacity(2 * joints.len());
        let mut w = Vec::new();
        for (a, &k) in joints.iter().enumerate() {
            let p = |f| params[osc_slot(k, f)];
            let nr = Neuron { tau_u: time_constant(p(TAU_U), settings), tau_v: time_constant(p(TAU_V), settings), beta: p(BETA).abs() };
            neurons.push(nr);
            neurons.push(nr);
            let (e, f) = (2 * a, 2 * a + 1);
            w.push((f, e, p(W_EF)));
            w.push((e, f, p(W_FE)));
            if structure.self_recurrent {
                w.push((e, e, p(W_EE)));
                w.push((f, f, p(W_FF)));
            }
        }
        for (l, &(from, to, kind)) in LINKS.iter().enumerate() {
            let (Some(a), Some(b)) = (local(from), local(to)) else { continue };
            if !link_active(kind, structure) {
                continue;
            }
            let s = link_slot(l);
            // ee, ef, fe, ff: from's (e|f) onto to's (e|f); the pair (i, j) is (target, source).
            w.push((2 * b, 2 * a, params[s]));
            w.push((2 * b + 1, 2 * a, params[s + 1]));
            w.push((2 * b, 2 * a + 1, params[s + 2]));
            w.push((2 * b + 1, 2 * a + 1, params[s + 3]));
        }
        let net = MatsuokaNetwork::new(&neurons, &w, settings.u0)?;
        let mut cpg = Self {
            net,
            joints: joints.to_vec(),
            gain: joints.iter().map(|&k| params[osc_slot(k, GAIN)]).collect(),
            offset: joints.iter().map(|&k| params[osc_slot(k, OFFSET)]).collect(),
        };
        cpg.reset();
        Ok(cpg)
    }

    /// The fixed initial state: v = 0; u = 0.1 on the extensor of right-side and waist
    /// oscillators and on the flexor of left-leg oscillators, 0 elsewhere. Starting the legs in
    /// anti-phase keeps the exactly symmetric (in-phase) solution, an invariant set of a
    /// symmetric network, from trapping the integration.
    pub fn reset(&mut self) {
        let n = self.net.len();
        let mut u = vec![0.0; n];
        for (a, &k) in self.joints.iter().enumerate() {
            u[2 * a + usize::from(is_left(k))] = 0.1;
        }
        self.net.set_state(&u, &vec![0.0; n]);
    }

    /// Target angle of local oscillator `a` in radians: gain·(y_e − y_f) + offset.
    #[inline]
    pub fn angle(&self, a: usize) -> f64 {
        self.gain[a] * (self.net.y(2 * a) - self.net.y(2 * a + 1)) + self.offset[a]
    }

    /// Output of every local oscillator, in radians.
    pub fn angles(&self, out: &mut [f64]) {
        for (a, o) in out.iter_mut().enumerate().take(self.joints.len()) {
            *o = self.angle(a);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_counts() {
        assert_eq!(SLOT_COUNT, 81 + 112);
        let all: Vec<usize> = (0..9).collect();
        let uni = Structure::PAPER;
        let bi = Structure { leg_links: LegLinks::Bidirectional, ..Structure::PAPER };
        assert_eq!(active_slots(&all, &uni).len(), 159);
        assert_eq!(active_slots(&all, &bi).len(), 175);
        let hips = [HIP_R, HIP_L];
        let selfr = Structure { self_recurrent: true, ..Structure::PAPER };
        assert_eq!(active_slots(&hips, &uni).len(), 2 * 7 + 8);
        assert_eq!(active_slots(&hips, &selfr).len(), 2 * 9 + 8);
        assert_eq!(slot_names().len(), SLOT_COUNT);
        assert_eq!(slot_names()[link_slot(link_index(HIP_R, KNEE_R).unwrap()) + 1], "hip_r->knee_r.ef");
    }
}
