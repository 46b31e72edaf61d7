//! Truncated Taylor series ("jets") for exact time derivatives of kinematics and dynamics.
//!
//! A [`Jet<N>`] holds the normalised Taylor coefficients of a scalar function of time around
//! some t₀: `f(t₀ + s) = Σ_{k<N} c[k]·s^k`, so `c[k] = f^(k)(t₀)/k!`. Sums, products and sin/cos
//! propagate the coefficients exactly (Griewank & Walther, *Evaluating Derivatives*, 2008,
//! ch. 13), which is how this crate gets q̇, q̈, q⃛ of a hand path through inverse kinematics and
//! τ, τ̇, τ̈ through inverse dynamics without finite differences.
//!
//! Differentiating a jet ([`Jet::dt`]) shifts its coefficients down and loses the top order: the
//! result's coefficient `N−1` is set to 0 and is *not* valid. Callers track validity: the torque
//! jet of an `N`-jet joint path is valid to order `N−3` (it uses q̈).

use std::ops::{Add, Mul, Neg, Sub};

/// Normalised Taylor coefficients `c[k] = f^(k)(t₀)/k!`, `k < N`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet<const N: usize>(pub [f64; N]);

const FACT: [f64; 12] = [1.0, 1.0, 2.0, 6.0, 24.0, 120.0, 720.0, 5040.0, 40320.0, 362880.0, 3628800.0, 39916800.0];

impl<const N: usize> Jet<N> {
    /// The constant function `v`.
    pub fn constant(v: f64) -> Self {
        let mut c = [0.0; N];
        if N > 0 {
            c[0] = v;
        }
        Jet(c)
    }

    /// Builds a jet from derivatives `d[k] = f^(k)(t₀)`.
    pub fn from_derivatives(d: [f64; N]) -> Self {
        let mut c = d;
        for (k, ck) in c.iter_mut().enumerate() {
            *ck /= FACT[k.min(FACT.len() - 1)];
        }
        Jet(c)
    }

    /// The value f(t₀).
    pub fn value(&self) -> f64 {
        self.0[0]
    }

    /// The k-th derivative f^(k)(t₀).
    pub fn derivative(&self, k: usize) -> f64 {
        self.0[k] * FACT[k.min(FACT.len() - 1)]
    }

    /// The time derivative as a jet; its top coefficient is not valid (set to 0).
    pub fn dt(&self) -> Self {
        let mut c = [0.0; N];
        for k in 0..N.saturating_sub(1) {
            c[k] = (k + 1) as f64 * self.0[k + 1];
        }
        Jet(c)
    }

    /// sin and cos of the jet, by the recurrences s' = c·θ', c' = −s·θ'
    /// (Griewank & Walther 2008, table 13.2).
    pub fn sin_cos(&self) -> (Self, Self) {
        let mut s = [0.0; N];
        let mut c = [0.0; N];
        if N == 0 {
            return (Jet(s), Jet(c));
        }
        s[0] = self.0[0].sin();
        c[0] = self.0[0].cos();
        for k in 1..N {
            let mut sk = 0.0;
            let mut ck = 0.0;
            for j in 1..=k {
                let jt = j as f64 * self.0[j];
                sk += jt * c[k - j];
                ck -= jt * s[k - j];
            }
            s[k] = sk / k as f64;
            c[k] = ck / k as f64;
        }
        (Jet(s), Jet(c))
    }
}

impl<const N: usize> Add for Jet<N> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        let mut c = self.0;
        for (a, b) in c.iter_mut().zip(o.0) {
            *a += b;
        }
        Jet(c)
    }
}

impl<const N: usize> Sub for Jet<N> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        let mut c = self.0;
        for (a, b) in c.iter_mut().zip(o.0) {
            *a -= b;
        }
        Jet(c)
    }
}

impl<const N: usize> Neg for Jet<N> {
    type Output = Self;
    fn neg(self) -> Self {
        let mut c = self.0;
        for a in c.iter_mut() {
            *a = -*a;
        }
        Jet(c)
    }
}

/// Cauchy product of the series (truncated at order N−1).
impl<const N: usize> Mul for Jet<N> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let mut c = [0.0; N];
        for k in 0..N {
            let mut acc = 0.0;
            for j in 0..=k {
                acc += self.0[j] * o.0[k - j];
            }
            c[k] = acc;
        }
        Jet(c)
    }
}

impl<const N: usize> Mul<f64> for Jet<N> {
    type Output = Self;
    fn mul(self, s: f64) -> Self {
        let mut c = self.0;
        for a in c.iter_mut() {
            *a *= s;
        }
        Jet(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// θ(t) = 0.3 + 2t − t² + 0.5t³ around t₀ = 0.2: sin θ and θ² against finite differences.
    #[test]
    fn sin_cos_and_products_match_finite_differences() {
        let theta = |t: f64| 0.3 + 2.0 * t - t * t + 0.5 * t * t * t;
        let t0 = 0.2;
        let d = [theta(t0), 2.0 - 2.0 * t0 + 1.5 * t0 * t0, -2.0 + 3.0 * t0, 3.0, 0.0];
        let j = Jet::<5>::from_derivatives(d);
        let (s, c) = j.sin_cos();
        let f = |t: f64| theta(t).sin() * theta(t).cos() * theta(t);
        let prod = s * c * j;
        let h = 1e-3;
        // Central differences of order 2 for the 1st..3rd derivatives.
        let d1 = (f(t0 + h) - f(t0 - h)) / (2.0 * h);
        let d2 = (f(t0 + h) - 2.0 * f(t0) + f(t0 - h)) / (h * h);
        let d3 = (f(t0 + 2.0 * h) - 2.0 * f(t0 + h) + 2.0 * f(t0 - h) - f(t0 - 2.0 * h)) / (2.0 * h * h * h);
        assert!((prod.value() - f(t0)).abs() < 1e-14);
        assert!((prod.derivative(1) - d1).abs() < 1e-5, "{} {}", prod.derivative(1), d1);
        assert!((prod.derivative(2) - d2).abs() < 1e-4, "{} {}", prod.derivative(2), d2);
        assert!((prod.derivative(3) - d3).abs() < 1e-3, "{} {}", prod.derivative(3), d3);
        // sin² + cos² = 1 to every order.
        let one = s * s + c * c;
        assert!((one.value() - 1.0).abs() < 1e-15);
        for k in 1..5 {
            assert!(one.0[k].abs() < 1e-13, "order {k}: {}", one.0[k]);
        }
    }

    #[test]
    fn dt_shifts_coefficients() {
        // f = t³ at t₀ = 1: f = 1, f' = 3, f'' = 6, f''' = 6.
        let f = Jet::<4>::from_derivatives([1.0, 3.0, 6.0, 6.0]);
        let g = f.dt();
        assert_eq!(g.derivative(0), 3.0);
        assert_eq!(g.derivative(1), 6.0);
        assert_eq!(g.derivative(2), 6.0);
        assert_eq!(g.0[3], 0.0);
    }
}
