//! P(hand in target disc) for a Gaussian hand distribution, by polar quadrature.
//!
//! The task achievement T_A of equation (4) needs, at each time of the tracking window, the
//! probability that the hand, distributed as N(m, Σ), lies in the target circle of radius r
//! around the centre c.
//!
//! # The planners' rule: polar about the mean, radial integral exact
//! Along the ray `x = m + s·d(θ)`, `d = (cos θ, sin θ)`, the density is
//! `exp(−s² q(θ)/2) / (2π√det Σ)` with `q = dᵀΣ⁻¹d`, so the radial integral over the part of the
//! ray inside the circle is closed-form:
//! ```text
//! mean inside:   p = 1/(2π√detΣ) ∫₀^{2π} (1 − e^{−S² q/2}) / q dθ,     S(θ) = −b·d + √((b·d)² − |b|² + r²)
//! mean outside:  p = 1/(2π√detΣ) ∫_window (e^{−S₁² q/2} − e^{−S₂² q/2}) / q dθ,  S₁,₂ = −b·d ∓ √(…)
//! ```
//! (b = m − c; the window is the cone of rays that hit the circle, half-angle asin(r/|b|)).
//! Inside, the integrand is smooth and periodic: the trapezoid rule (spectrally accurate,
//! Trefethen & Weideman 2014, *SIAM Review* 56:385) with 128 angles. Outside, the substitution
//! θ = θ₀ + β sin φ removes the square-root behaviour at the tangent rays and Gauss–Legendre
//! (256 nodes) integrates in φ. Because the radial part is exact, the rule stays accurate for
//! hand SDs far below r (a planner pushing the SD to 1 mm cannot exploit quadrature error, as
//! it did with a fixed area rule: values up to 1.001), and p exceeds 1 only by the trapezoid
//! error of the full-plane integral (< 1e-12 for SD ratios below 3, 3e-6 at ratio 10).
//! Gradients (for T_A's derivatives) differentiate the same sums: through S (∂S/∂b) for the
//! mean, through q (∂q/∂Σ = −Σ⁻¹ddᵀΣ⁻¹) and det Σ for the covariance; in the window case the
//! integrand vanishes at the window's ends, so moving ends add nothing (Leibniz).
//!
//! # The check: an area rule about the disc centre
//! [`DiscQuadrature::probability_area`] integrates `∫₀^r ∫₀^{2π} N(c + ρ(cos θ, sin θ)) ρ dθ dρ`
//! by Gauss–Legendre in ρ × trapezoid in θ: a different discretisation of the same integral,
//! accurate when the SD is not much below r/8. Tests compare the two with each other, with a
//! closed form, and with Monte Carlo (within three standard errors).
//!
//! A floor ε² I with ε = 0.1 mm is added to Σ, so a plan with zero command (zero covariance)
//! still has a finite, smooth p.

use biomim_sim_arm::Rng;
use nalgebra::Matrix2;

/// SD floor added to the hand covariance (m).
pub const COVARIANCE_FLOOR_M: f64 = 1e-4;

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton on P_n from Chebyshev guesses).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 {
                1.0
            } else if n == 1 {
                z
            } else {
                p1
            };
            let pn1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (z * pn - pn1) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    // Ascending order.
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|a, b| x[*a].total_cmp(&x[*b]));
    (idx.iter().map(|&i| x[i]).collect(), idx.iter().map(|&i| w[i]).collect())
}

/// Quadrature rules of the disc.
#[derive(Debug, Clone)]
pub struct DiscQuadrature {
    pub radius: f64,
    /// Trapezoid angles (mean inside): cos, sin.
    ring: Vec<(f64, f64)>,
    /// Gauss–Legendre nodes and weights on [−π/2, π/2] (mean outside).
    window: Vec<(f64, f64)>,
    /// Area rule (check): offsets from the centre and weights.
    area: Vec<(f64, f64, f64)>,
}

/// p, ∂p/∂m and ∂p/∂Σ.
#[derive(Debug, Clone, Copy)]
pub struct DiscProbability {
    pub p: f64,
    pub dp_dm: [f64; 2],
    pub dp_dcov: Matrix2<f64>,
}

impl DiscQuadrature {
    /// `n_ring` trapezoid angles, `n_window` Gauss–Legendre nodes; the check rule has
    /// `n_r` × `n_theta` nodes.
    pub fn new(radius: f64, n_ring: usize, n_window: usize, n_r: usize, n_theta: usize) -> Self {
        let ring = (0..n_ring).map(|i| (2.0 * std::f64::consts::PI * (i as f64 + 0.5) / n_ring as f64).sin_cos()).map(|(s, c)| (c, s)).collect();
        let (xg, wg) = gauss_legendre(n_window);
        let h = 0.5 * std::f64::consts::PI;
        let window = xg.iter().zip(&wg).map(|(x, w)| (h * x, h * w)).collect();
        let (xr, wr) = gauss_legendre(n_r);
        let dth = 2.0 * std::f64::consts::PI / n_theta as f64;
        let mut area = Vec::with_capacity(n_r * n_theta);
        for (x, wx) in xr.iter().zip(&wr) {
            let rho = 0.5 * radius * (x + 1.0);
            let wrho = 0.5 * radius * wx * rho * dth;
            for j in 0..n_theta {
                let th = (j as f64 + 0.5) * dth;
                area.push((rho * th.cos(), rho * th.sin(), wrho));
            }
        }
        DiscQuadrature { radius, ring, window, area }
    }

    /// 128 ring angles, 256 window nodes; 16 × 48 check rule. (Measured: |error| < 1e-5 for
    /// hand SDs from 0.3 mm to 1 cm with SD ratios up to 10, the mean anywhere; a 64-node
    /// window erred by up to 3e-3 just outside the edge at SD ratio 10. The hand SD ratios of
    /// the plans here are below 3, where the ring rule is exact to rounding.)
    pub fn standard(radius: f64) -> Self {
        DiscQuadrature::new(radius, 128, 256, 16, 48)
    }

    fn floored(cov: &Matrix2<f64>) -> Matrix2<f64> {
        let e2 = COVARIANCE_FLOOR_M * COVARIANCE_FLOOR_M;
        let s = 0.5 * (cov + cov.transpose());
        s + Matrix2::identity() * e2
    }

    /// P(x ∈ disc(centre, r)) for x ~ N(mean, cov + ε²I), the planners' rule.
    pub fn probability(&self, centre: [f64; 2], mean: [f64; 2], cov: &Matrix2<f64>) -> f64 {
        self.evaluate(centre, mean, cov, false).p
    }

    /// p with its gradients (module docs).
    pub fn probability_with_gradient(&self, centre: [f64; 2], mean: [f64; 2], cov: &Matrix2<f64>) -> DiscProbability {
        self.evaluate(centre, mean, cov, true)
    }

    fn evaluate(&self, centre: [f64; 2], mean: [f64; 2], cov: &Matrix2<f64>, grad: bool) -> DiscProbability {
        let zero = DiscProbability { p: 0.0, dp_dm: [0.0; 2], dp_dcov: Matrix2::zeros() };
        let s = Self::floored(cov);
        let det = s[(0, 0)] * s[(1, 1)] - s[(0, 1)] * s[(1, 0)];
        if !(det > 0.0) || !det.is_finite() {
            return zero;
        }
        let (ia, ib, ic) = (s[(1, 1)] / det, -s[(0, 1)] / det, s[(0, 0)] / det);
        let kk = 1.0 / (2.0 * std::f64::consts::PI * det.sqrt());
        let r2 = self.radius * self.radius;
        let b = [mean[0] - centre[0], mean[1] - centre[1]];
        let bb = b[0] * b[0] + b[1] * b[1];
        let (mut sum, mut gm, mut gq) = (0.0, [0.0; 2], [0.0; 3]);
        // One node: direction d, weight w (including the Jacobian of any substitution).
        let mut node = |d: (f64, f64), w: f64, inside: bool| {
            let (dx, dy) = d;
            let vx = ia * dx + ib * dy;
            let vy = ib * dx + ic * dy;
            let q = dx * vx + dy * vy;
            let bd = b[0] * dx + b[1] * dy;
            let disc = (bd * bd - bb + r2).max(0.0);
            let sq = disc.sqrt();
            let (g, dg_dq, dgb) = if inside {
                let sv = -bd + sq;
                let e = (-0.5 * sv * sv * q).exp();
                let g = (1.0 - e) / q;
                let dg_ds = sv * e;
                let dg_dq = (0.5 * sv * sv * e * q - (1.0 - e)) / (q * q);
                // ∂S/∂b = −d + (bd·d − b)/sq
                let dsb = if sq > 0.0 { [-dx + (bd * dx - b[0]) / sq, -dy + (bd * dy - b[1]) / sq] } else { [-dx, -dy] };
                (g, dg_dq, [dg_ds * dsb[0], dg_ds * dsb[1]])
            } else {
                let (s1, s2) = (-bd - sq, -bd + sq);
                let (e1, e2) = ((-0.5 * s1 * s1 * q).exp(), (-0.5 * s2 * s2 * q).exp());
                let g = (e1 - e2) / q;
                let dg_dq = ((-0.5 * s1 * s1 * e1 + 0.5 * s2 * s2 * e2) * q - (e1 - e2)) / (q * q);
                let (gs1, gs2) = (-s1 * e1, s2 * e2);
                let t = if sq > 0.0 { [(bd * dx - b[0]) / sq, (bd * dy - b[1]) / sq] } else { [0.0, 0.0] };
                // ∂S₁/∂b = −d − t, ∂S₂/∂b = −d + t
                (g, dg_dq, [gs1 * (-dx - t[0]) + gs2 * (-dx + t[0]), gs1 * (-dy - t[1]) + gs2 * (-dy + t[1])])
            };
            sum += w * g;
            if grad {
                gm[0] += w * dgb[0];
                gm[1] += w * dgb[1];
                // ∂q/∂Σ = −v vᵀ
                gq[0] -= w * dg_dq * vx * vx;
                gq[1] -= w * dg_dq * vx * vy;
                gq[2] -= w * dg_dq * vy * vy;
            }
        };
        if bb < r2 {
            let w = 2.0 * std::f64::consts::PI / self.ring.len() as f64;
            for &d in &self.ring {
                node(d, w, true);
            }
        } else {
            let th0 = (-b[1]).atan2(-b[0]);
            let beta = (self.radius / bb.sqrt()).min(1.0).asin();
            for &(phi, wphi) in &self.window {
                let th = th0 + beta * phi.sin();
                node((th.cos(), th.sin()), wphi * beta * phi.cos(), false);
            }
        }
        let p = kk * sum;
        if !grad {
            return DiscProbability { p, dp_dm: [0.0; 2], dp_dcov: Matrix2::zeros() };
        }
        let sinv = Matrix2::new(ia, ib, ib, ic);
        let dcov = Matrix2::new(gq[0], gq[1], gq[1], gq[2]) * kk - sinv * (0.5 * p);
        DiscProbability { p, dp_dm: [kk * gm[0], kk * gm[1]], dp_dcov: dcov }
    }

    /// The check: the area rule about the disc centre (module docs).
    pub fn probability_area(&self, centre: [f64; 2], mean: [f64; 2], cov: &Matrix2<f64>) -> f64 {
        let s = Self::floored(cov);
        let det = s[(0, 0)] * s[(1, 1)] - s[(0, 1)] * s[(1, 0)];
        if !(det > 0.0) {
            return 0.0;
        }
        let (ia, ib, ic) = (s[(1, 1)] / det, -s[(0, 1)] / det, s[(0, 0)] / det);
        let norm = 1.0 / (2.0 * std::f64::consts::PI * det.sqrt());
        let (ox, oy) = (centre[0] - mean[0], centre[1] - mean[1]);
        let mut p = 0.0;
        for &(ax, ay, w) in &self.area {
            let (dx, dy) = (ox + ax, oy + ay);
            p += w * (-0.5 * (ia * dx * dx + 2.0 * ib * dx * dy + ic * dy * dy)).exp();
        }
        p * norm
    }
}

/// Monte Carlo estimate of P(x ∈ disc) for x ~ N(mean, cov + ε²I): the share of `n` samples
/// inside, and its standard error.
pub fn monte_carlo_probability(centre: [f64; 2], radius: f64, mean: [f64; 2], cov: &Matrix2<f64>, n: usize, rng: &mut Rng) -> Option<(f64, f64)> {
    let s = DiscQuadrature::floored(cov);
    let l = s.cholesky()?.l();
    let mut inside = 0usize;
    for _ in 0..n {
        let (z1, z2) = (rng.normal(), rng.normal());
        let x = mean[0] + l[(0, 0)] * z1 - centre[0];
        let y = mean[1] + l[(1, 0)] * z1 + l[(1, 1)] * z2 - centre[1];
        if x * x + y * y <= radius * radius {
            inside += 1;
        }
    }
    let p = inside as f64 / n as f64;
    Some((p, (p * (1.0 - p) / n as f64).sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cases() -> Vec<([f64; 2], Matrix2<f64>)> {
        // (mean offset from the centre, covariance): centred, off-centre, at the edge, outside,
        // anisotropic and rotated; SDs from r/8 to 2r for r = 0.025 m.
        vec![
            ([0.0, 0.0], Matrix2::new(1e-4, 0.0, 0.0, 1e-4)),
            ([0.01, -0.005], Matrix2::new(5e-5, 2e-5, 2e-5, 8e-5)),
            ([0.025, 0.0], Matrix2::new(2e-5, 0.0, 0.0, 2e-5)),
            ([0.0, 0.04], Matrix2::new(1e-4, -3e-5, -3e-5, 6e-5)),
            ([-0.012, 0.01], Matrix2::new(1.0e-5, 0.0, 0.0, 1.0e-5)),
            ([0.005, 0.0], Matrix2::new(2.5e-3, 0.0, 0.0, 2.5e-3)),
        ]
    }

    #[test]
    fn gauss_legendre_integrates_polynomials() {
        let (x, w) = gauss_legendre(8);
        assert!((w.iter().sum::<f64>() - 2.0).abs() < 1e-14);
        // Exact for degree 15: ∫ x^14 = 2/15.
        let s: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(14)).sum();
        assert!((s - 2.0 / 15.0).abs() < 1e-14);
    }

    /// The planners' rule against the area rule (where that is accurate), against a fine
    /// version of itself (small SDs, mean near the edge on both sides), and a closed form.
    #[test]
    fn rules_agree_and_match_closed_form() {
        let r = 0.025;
        let q = DiscQuadrature::standard(r);
        let fine = DiscQuadrature::new(r, 8192, 2048, 64, 256);
        for (off, cov) in cases() {
            let p = q.probability([0.0, 0.0], off, &cov);
            let pa = fine.probability_area([0.0, 0.0], off, &cov);
            assert!((p - pa).abs() < 1e-6, "{off:?}: {p} vs area {pa}");
            assert!((q.probability_area([0.0, 0.0], off, &cov) - pa).abs() < 1e-6);
        }
        // Small SDs (down to r/50) and means near the boundary on both sides.
        for sd in [0.0003, 0.001, 0.003, 0.01] {
            for d in [0.0, 0.02, 0.024, 0.0249, 0.025, 0.02500001, 0.0251, 0.026, 0.03] {
                for (rot, aniso) in [(0.0, 1.0), (0.7, 3.0), (1.3, 10.0)] {
                    let (s, c) = f64::sin_cos(rot);
                    let rm = Matrix2::new(c, -s, s, c);
                    let cov = rm * Matrix2::new(sd * sd * aniso, 0.0, 0.0, sd * sd / aniso) * rm.transpose();
                    let off = [d * 0.6, d * 0.8];
                    let p = q.probability([0.0, 0.0], off, &cov);
                    let pf = fine.probability([0.0, 0.0], off, &cov);
                    assert!((p - pf).abs() < 1e-5, "sd {sd} d {d}: {p} vs {pf}");
                    // The fixed area rule overshot 1 by ~1e-3 here, which TOPS exploited. The
                    // ring rule's excess is the trapezoid error of ∫1/q, ~((ρ−1)/(ρ+1))^(n/2) for
                    // the SD ratio ρ: 3e-6 at ρ = 10, < 1e-12 at ρ <= 3.
                    let bound = if aniso >= 10.0 { 1e-5 } else { 1e-12 };
                    assert!(p <= 1.0 + bound, "sd {sd} d {d} rot {rot}: p = {p} > 1");
                }
            }
        }
        // Centred isotropic: p = 1 − exp(−r²/2σ²) (σ² includes the floor).
        let s2 = 1e-4 + COVARIANCE_FLOOR_M * COVARIANCE_FLOOR_M;
        let p = q.probability([0.3, 0.1], [0.3, 0.1], &Matrix2::new(1e-4, 0.0, 0.0, 1e-4));
        assert!((p - (1.0 - (-r * r / (2.0 * s2)).exp())).abs() < 1e-12);
    }

    /// The quadrature against Monte Carlo (100 000 samples) within three standard errors.
    #[test]
    fn quadrature_matches_monte_carlo() {
        let r = 0.025;
        let q = DiscQuadrature::standard(r);
        let mut rng = Rng::seed_from(2024);
        for (off, cov) in cases() {
            let p = q.probability([0.1, 0.2], [0.1 + off[0], 0.2 + off[1]], &cov);
            let pa = q.probability_area([0.1, 0.2], [0.1 + off[0], 0.2 + off[1]], &cov);
            let (mc, se) = monte_carlo_probability([0.1, 0.2], r, [0.1 + off[0], 0.2 + off[1]], &cov, 100_000, &mut rng).unwrap();
            assert!((p - mc).abs() <= 3.0 * se.max(1e-4), "{off:?}: {p} vs {mc} ± {se}");
            assert!((pa - mc).abs() <= 3.0 * se.max(1e-4), "area rule {off:?}: {pa} vs {mc} ± {se}");
        }
    }

    #[test]
    fn gradients_match_finite_differences() {
        let r = 0.025;
        let q = DiscQuadrature::standard(r);
        let mut all = cases();
        all.push(([0.02, 0.005], Matrix2::new(2e-6, 5e-7, 5e-7, 1e-6)));
        all.push(([0.0, 0.026], Matrix2::new(1e-6, 0.0, 0.0, 4e-6)));
        for (off, cov) in all {
            let c = [0.0, 0.0];
            let g = q.probability_with_gradient(c, off, &cov);
            assert!((g.p - q.probability(c, off, &cov)).abs() < 1e-14);
            let h = 1e-7;
            for i in 0..2 {
                let mut mp = off;
                let mut mm = off;
                mp[i] += h;
                mm[i] -= h;
                let fd = (q.probability(c, mp, &cov) - q.probability(c, mm, &cov)) / (2.0 * h);
                assert!((fd - g.dp_dm[i]).abs() < 1e-5 * (1.0 + g.dp_dm[0].abs().max(g.dp_dm[1].abs())), "dm {i}: {fd} {}", g.dp_dm[i]);
            }
            let hs = 1e-9;
            for (a, b) in [(0, 0), (1, 1), (0, 1)] {
                let mut e = Matrix2::zeros();
                e[(a, b)] = hs;
                e[(b, a)] = hs;
                let fd = (q.probability(c, off, &(cov + e)) - q.probability(c, off, &(cov - e))) / 2.0;
                let an = (g.dp_dcov.component_mul(&e)).sum();
                let scale = hs * g.dp_dcov.amax();
                assert!((fd - an).abs() < 1e-4 * scale + 1e-12, "dΣ ({a},{b}): {fd} {an}");
            }
        }
    }
}
