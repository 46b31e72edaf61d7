//! The five staged steps of the paper (section I.C, Fig. 1): which oscillators each step
//! simulates, which parameter slots its genes set (several slots per gene where the structure is
//! symmetric), which joints it is scored on, and how it inherits from the step before.
//!
//! | step | oscillators simulated and scored | genes |
//! |---|---|---|
//! | (i) hips | hip_r, hip_l | both hip oscillators, hip ↔ hip links |
//! | (ii) one leg | hip_r, hip_l, knee_r, ankle_r | those oscillators and their links |
//! | (iii) lower body | six leg joints | right leg's oscillators and links, mirrored onto the left; hip ↔ hip weights symmetric |
//! | (iv) upper body | all nine | waist oscillators, waist links, waist ↔ hip links; lower body held |
//! | (v) whole | all nine | every free slot |
//!
//! Inheritance (paper, step (ii)): a gene whose slot was fitted in an earlier step starts at that
//! value plus a uniform random value in [−0.045, 0.045]; every other gene starts uniform over
//! the coded range.

use biomim_cpg::biped::{active_slots, link_index, link_slot, osc_slot, ANKLE_L, ANKLE_R, HIP_L, HIP_R, JOINTS, KNEE_L, KNEE_R, LINKS};
use biomim_protocol::ga::{StepId, Structure};

/// The plan of one staged step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepPlan {
    pub step: StepId,
    pub structure: Structure,
    /// Oscillators simulated, which are also the joints scored.
    pub joints: Vec<usize>,
    /// For each gene, the parameter slots it sets (first = the primary slot).
    pub genes: Vec<Vec<usize>>,
}

/// Mirror of a joint: right leg ↔ left leg; waist joints map to themselves.
pub fn mirror(j: usize) -> usize {
    match j {
        HIP_R => HIP_L,
        KNEE_R => KNEE_L,
        ANKLE_R => ANKLE_L,
        HIP_L => HIP_R,
        KNEE_L => KNEE_R,
        ANKLE_L => ANKLE_R,
        w => w,
    }
}

/// Mirror of a slot (oscillator field or link weight).
pub fn mirror_slot(slot: usize) -> usize {
    let osc_slots = link_slot(0);
    if slot < osc_slots {
        let per = osc_slots / JOINTS.len();
        osc_slot(mirror(slot / per), slot % per)
    } else {
        let l = (slot - osc_slots) / 4;
        let (f, t, _) = LINKS[l];
        let m = link_index(mirror(f), mirror(t)).expect("every link has a mirror");
        link_slot(m) + (slot - osc_slots) % 4
    }
}

impl StepPlan {
    pub fn new(step: StepId, structure: Structure) -> Self {
        let lower = vec![HIP_R, KNEE_R, ANKLE_R, HIP_L, KNEE_L, ANKLE_L];
        let all: Vec<usize> = (0..JOINTS.len()).collect();
        let (joints, genes): (Vec<usize>, Vec<Vec<usize>>) = match step {
            StepId::Hips => {
                let j = vec![HIP_R, HIP_L];
                let g = active_slots(&j, &structure).into_iter().map(|s| vec![s]).collect();
                (j, g)
            }
            StepId::OneLeg => {
                let j = vec![HIP_R, KNEE_R, ANKLE_R, HIP_L];
                let g = active_slots(&j, &structure).into_iter().map(|s| vec![s]).collect();
                (j, g)
            }
            StepId::LowerBody => {
                // Symmetric: every right-side slot (and the hip_r → hip_l link) is a gene that
                // also sets its mirror; left-side slots have no gene of their own.
                let g = mirrored_genes(active_slots(&lower, &structure));
                (lower, g)
            }
            StepId::UpperBody => {
                let lower_slots = active_slots(&lower, &structure);
                let g = active_slots(&all, &structure).into_iter().filter(|s| !lower_slots.contains(s)).map(|s| vec![s]).collect();
                (all, g)
            }
            StepId::Whole if structure.symmetric_legs => {
                // Ours (`Structure::symmetric_legs`): the legs stay mirrored as in step (iii),
                // the waist's own slots (their own mirrors) free.
                let g = mirrored_genes(active_slots(&all, &structure));
                (all, g)
            }
            StepId::Whole => {
                let g = active_slots(&all, &structure).into_iter().map(|s| vec![s]).collect();
                (all, g)
            }
            // Step (vi) tunes the walk, not the network: its genes set no network slot
            // (`crate::walking::WalkTuning` decodes them).
            // (The free biped's plan has more: [`Self::for_walk`].)
            StepId::Walk => (all, vec![Vec::new(); crate::walking::GENES]),
        };
        Self { step, structure, joints, genes }
    }

    /// Step (vi)'s plan for problem `w`'s mode and genes (the free biped has the coronal genes
    /// too; `crate::walking::genes`).
    pub fn for_walk(structure: Structure, w: &biomim_protocol::ga::WalkProblem) -> Self {
        let mut plan = Self::new(StepId::Walk, structure);
        plan.genes = vec![Vec::new(); crate::walking::genes(w.sagittal, w.hip_rotation, w.knee_genes)];
        plan
    }

    /// Writes decoded gene values into a copy of `base`.
    pub fn apply(&self, base: &[f64], values: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend_from_slice(base);
        for (slots, &v) in self.genes.iter().zip(values) {
            for &s in slots {
                out[s] = v;
            }
        }
    }

    pub fn bits(&self, bits_per_gene: u32) -> usize {
        self.genes.len() * bits_per_gene as usize
    }
}

/// The genes of a symmetric step over `slots`: a slot that is its own mirror (a waist
/// oscillator's, a waist–waist link) is a gene; a right-side slot is a gene that also sets its
/// left mirror; a left-side slot has no gene of its own.
fn mirrored_genes(slots: Vec<usize>) -> Vec<Vec<usize>> {
    slots
        .into_iter()
        .filter_map(|s| {
            let m = mirror_slot(s);
            if m == s {
                Some(vec![s])
            } else {
                is_right_side(s).then(|| vec![s, m])
            }
        })
        .collect()
}

/// A slot of the right side, the gene of its mirror pair in a symmetric step: a right-leg
/// oscillator's, or a link from a right-leg joint, or a link to one from a joint that is not of
/// the left leg (the hip_r → hip_l link, not its hip_l → hip_r mirror; a waist → hip_r link,
/// not the waist → hip_l).
fn is_right_side(slot: usize) -> bool {
    let right = |j: usize| matches!(j, HIP_R | KNEE_R | ANKLE_R);
    let left = |j: usize| matches!(j, HIP_L | KNEE_L | ANKLE_L);
    let osc_slots = link_slot(0);
    if slot < osc_slots {
        right(slot / (osc_slots / JOINTS.len()))
    } else {
        let (f, t, _) = LINKS[(slot - osc_slots) / 4];
        right(f) || (!left(f) && right(t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use biomim_protocol::ga::LegLinks;

    const UNI: Structure = Structure::PAPER;

    #[test]
    fn gene_counts() {
        assert_eq!(StepPlan::new(StepId::Hips, UNI).genes.len(), 22);
        let selfr = Structure { self_recurrent: true, ..UNI };
        assert_eq!(StepPlan::new(StepId::Hips, selfr).genes.len(), 26);
        // (ii): 4 oscillators × 7 + hip↔hip 8 + hip→knee→ankle 8.
        assert_eq!(StepPlan::new(StepId::OneLeg, UNI).genes.len(), 28 + 16);
        let bi = Structure { leg_links: LegLinks::Bidirectional, ..UNI };
        assert_eq!(StepPlan::new(StepId::OneLeg, bi).genes.len(), 28 + 24);
        // (iii): right leg 3 × 7 + one hip link 4 + right chain 8.
        let lb = StepPlan::new(StepId::LowerBody, UNI);
        assert_eq!(lb.genes.len(), 21 + 4 + 8);
        assert!(lb.genes.iter().all(|g| g.len() == 2));
        // (iv): waist 3 × 7 + waist links 24 + waist↔hip 48.
        assert_eq!(StepPlan::new(StepId::UpperBody, UNI).genes.len(), 21 + 24 + 48);
        assert_eq!(StepPlan::new(StepId::Whole, UNI).genes.len(), 159);
    }

    /// The symmetric step (v) sets every slot of the whole step once, and whatever its genes'
    /// values the network it writes is its own mirror image (the legs alike, half a cycle
    /// apart only through their targets).
    #[test]
    fn the_symmetric_whole_step_keeps_the_legs_mirrored() {
        let sym = Structure { symmetric_legs: true, ..UNI };
        let plan = StepPlan::new(StepId::Whole, sym);
        // Oscillators: 3 waist + 3 right leg, × 7; hip_r → hip_l 4; the right chain 8; waist
        // links 24; waist ↔ right hip 24 (of the 48 waist ↔ hip).
        assert_eq!(plan.genes.len(), 42 + 4 + 8 + 24 + 24);
        let mut set: Vec<usize> = plan.genes.iter().flatten().copied().collect();
        set.sort_unstable();
        let free = StepPlan::new(StepId::Whole, UNI);
        let mut all: Vec<usize> = free.genes.iter().flatten().copied().collect();
        all.sort_unstable();
        assert_eq!(set, all, "the same slots as the paper's step (v), each once");
        let values: Vec<f64> = (0..plan.genes.len()).map(|k| ((k * 37 % 101) as f64 - 50.0) / 10.0).collect();
        let mut out = Vec::new();
        plan.apply(&vec![0.0; biomim_cpg::biped::SLOT_COUNT], &values, &mut out);
        for s in all {
            assert_eq!(out[s], out[mirror_slot(s)], "slot {s} and its mirror {}", mirror_slot(s));
        }
        // The paper's step (v) lets them part.
        let values: Vec<f64> = (0..free.genes.len()).map(|k| k as f64).collect();
        free.apply(&vec![0.0; biomim_cpg::biped::SLOT_COUNT], &values, &mut out);
        assert!(free.genes.iter().flatten().any(|&s| out[s] != out[mirror_slot(s)]));
    }

    #[test]
    fn mirror_is_an_involution() {
        for s in 0..biomim_cpg::biped::SLOT_COUNT {
            assert_eq!(mirror_slot(mirror_slot(s)), s);
        }
        let hr = link_slot(link_index(HIP_R, HIP_L).unwrap());
        let hl = link_slot(link_index(HIP_L, HIP_R).unwrap());
        assert_eq!(mirror_slot(hr + 1), hl + 1);
    }
}
