//! Equation (1) of the paper (Matsuoka 1985):
//!
//! ```text
//! T_u du_i/dt = −u_i − β v_i − Σ_j w_ij y_j + u0 + feed_i
//! T_v dv_i/dt = −v_i + y_i
//! y_i = max(0, u_i)
//! ```
//!
//! Integrated with the classical fourth-order Runge–Kutta method at a fixed step `dt`. RK4 is
//! stable for dt/T_u up to about 2.78 on the linear part; the biped network keeps T_u ≥ 2·dt
//! (see `biped::TAU_MIN_STEPS`). The hot loop ([`MatsuokaNetwork::step`]) allocates nothing: all
//! scratch buffers are sized at construction.

/// A Matsuoka network of `n` neurons with per-neuron time constants and adaptation, and a sparse
/// list of connections.
#[derive(Debug, Clone)]
pub struct MatsuokaNetwork {
    n: usize,
    inv_tau_u: Vec<f64>,
    inv_tau_v: Vec<f64>,
    beta: Vec<f64>,
    /// `(i, j, w_ij)`: neuron j inhibits neuron i with weight w_ij (negative = excitatory).
    weights: Vec<(u32, u32, f64)>,
    /// The same weights as a dense column-major matrix, columns padded to `n_pad` rows: the
    /// inner loop `du -= y_j · W[:, j]` vectorises and skips silent neurons (y_j = 0), and it
    /// accumulates in the same order (j ascending) as the sparse sum, so results are identical.
    wcol: Vec<f64>,
    n_pad: usize,
    /// Tonic input u0 (the same for every neuron).
    pub u0: f64,
    /// Feedback input feed_i, set by the caller before each step (touch sensors, entrainment).
    pub feed: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    // RK4 scratch: stage derivatives and the trial state.
    ku: [Vec<f64>; 4],
    kv: [Vec<f64>; 4],
    tu: Vec<f64>,
    tv: Vec<f64>,
    y: Vec<f64>,
}

/// Parameters of one neuron of equation (1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neuron {
    pub tau_u: f64,
    pub tau_v: f64,
    pub beta: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NetworkError {
    #[error("neuron {0}: time constants must be finite and > 0 (T_u = {1}, T_v = {2})")]
    TimeConstant(usize, f64, f64),
    #[error("neuron {0}: β = {1} is not finite")]
    Beta(usize, f64),
    #[error("connection {0} → {1}: neuron index out of range (n = {2})")]
    Index(usize, usize, usize),
    #[error("connection {0} → {1}: weight {2} is not finite")]
    Weight(usize, usize, f64),
}

impl MatsuokaNetwork {
    /// Builds a network. `weights` holds `(i, j, w_ij)` triples: j's output inhibits i.
    pub fn new(neurons: &[Neuron], weights: &[(usize, usize, f64)], u0: f64) -> Result<Self, NetworkError> {
        let n = neurons.len();
        for (i, nr) in neurons.iter().enumerate() {
            if !(nr.tau_u.is_finite() && nr.tau_u > 0.0 && nr.tau_v.is_finite() && nr.tau_v > 0.0) {
                return Err(NetworkError::TimeConstant(i, nr.tau_u, nr.tau_v));
            }
            if !nr.beta.is_finite() {
                return Err(NetworkError::Beta(i, nr.beta));
            }
        }
        let mut ws = Vec::with_capacity(weights.len());
        for &(i, j, w) in weights {
            if i >= n || j >= n {
                return Err(NetworkError::Index(j, i, n));
            }
            if !w.is_finite() {
                return Err(NetworkError::Weight(j, i, w));
            }
            if w != 0.0 {
                ws.push((i as u32, j as u32, w));
            }
        }
        // Sorting by target neuron keeps the accumulation order fixed and cache friendly.
        ws.sort_by_key(|&(i, j, _)| (i, j));
        let n_pad = n.div_ceil(4) * 4;
        let mut wcol = vec![0.0; n_pad * n];
        for &(i, j, w) in &ws {
            wcol[j as usize * n_pad + i as usize] += w;
        }
        let z = || vec![0.0; n];
        let zp = || vec![0.0; n_pad];
        Ok(Self {
            wcol,
            n_pad,
            n,
            inv_tau_u: neurons.iter().map(|x| 1.0 / x.tau_u).collect(),
            inv_tau_v: neurons.iter().map(|x| 1.0 / x.tau_v).collect(),
            beta: neurons.iter().map(|x| x.beta).collect(),
            weights: ws,
            u0,
            feed: z(),
            u: z(),
            v: z(),
            ku: [zp(), zp(), zp(), zp()],
            kv: [z(), z(), z(), z()],
            tu: z(),
            tv: z(),
            y: z(),
        })
    }

    pub fn len(&self) -> usize {
        self.n
    }

    /// Number of non-zero connections.
    pub fn weight_count(&self) -> usize {
        self.weights.len()
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Membrane potentials u_i.
    pub fn u(&self) -> &[f64] {
        &self.u
    }

    /// Adaptation states v_i.
    pub fn v(&self) -> &[f64] {
        &self.v
    }

    /// Output of neuron i, y_i = max(0, u_i).
    #[inline]
    pub fn y(&self, i: usize) -> f64 {
        self.u[i].max(0.0)
    }

    /// Sets the state. Panics if the slices are not `len()` long (a caller bug, not input).
    pub fn set_state(&mut self, u: &[f64], v: &[f64]) {
        self.u.copy_from_slice(u);
        self.v.copy_from_slice(v);
    }

    /// True when any state is NaN, infinite or beyond `limit` in magnitude.
    pub fn diverged(&self, limit: f64) -> bool {
        self.u.iter().chain(&self.v).any(|x| !(x.abs() <= limit))
    }

    /// Derivatives of (u, v) at state (su, sv) into (du, dv).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn deriv(
        n: usize,
        inv_tau_u: &[f64],
        inv_tau_v: &[f64],
        beta: &[f64],
        wcol: &[f64],
        n_pad: usize,
        u0: f64,
        feed: &[f64],
        su: &[f64],
        sv: &[f64],
        y: &mut [f64],
        du: &mut [f64],
        dv: &mut [f64],
    ) {
        for i in 0..n {
            y[i] = su[i].max(0.0);
            du[i] = u0 + feed[i] - su[i] - beta[i] * sv[i];
        }
        for d in &mut du[n..n_pad] {
            *d = 0.0;
        }
        for (j, col) in wcol.chunks_exact(n_pad).enumerate() {
            let yj = y[j];
            if yj != 0.0 {
                for (d, &w) in du[..n_pad].iter_mut().zip(col) {
                    *d -= yj * w;
                }
            }
        }
        for i in 0..n {
            du[i] *= inv_tau_u[i];
            dv[i] = (y[i] - sv[i]) * inv_tau_v[i];
        }
    }

    /// One RK4 step of length `dt` with the current `feed`.
    pub fn step(&mut self, dt: f64) {
        let n = self.n;
        let Self { inv_tau_u, inv_tau_v, beta, wcol, n_pad, u0, feed, u, v, ku, kv, tu, tv, y, .. } = self;
        let n_pad = *n_pad;
        let u0 = *u0;
        let [k1u, k2u, k3u, k4u] = ku;
        let [k1v, k2v, k3v, k4v] = kv;
        Self::deriv(n, inv_tau_u, inv_tau_v, beta, wcol, n_pad, u0, feed, u, v, y, k1u, k1v);
        for i in 0..n {
            tu[i] = u[i] + 0.5 * dt * k1u[i];
            tv[i] = v[i] + 0.5 * dt * k1v[i];
        }
        Self::deriv(n, inv_tau_u, inv_tau_v, beta, wcol, n_pad, u0, feed, tu, tv, y, k2u, k2v);
        for i in 0..n {
            tu[i] = u[i] + 0.5 * dt * k2u[i];
            tv[i] = v[i] + 0.5 * dt * k2v[i];
        }
        Self::deriv(n, inv_tau_u, inv_tau_v, beta, wcol, n_pad, u0, feed, tu, tv, y, k3u, k3v);
        for i in 0..n {
            tu[i] = u[i] + dt * k3u[i];
            tv[i] = v[i] + dt * k3v[i];
        }
        Self::deriv(n, inv_tau_u, inv_tau_v, beta, wcol, n_pad, u0, feed, tu, tv, y, k4u, k4v);
        let h = dt / 6.0;
        for i in 0..n {
            u[i] += h * (k1u[i] + 2.0 * k2u[i] + 2.0 * k3u[i] + k4u[i]);
            v[i] += h * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
    }
}

/// A two-neuron oscillator (extensor 0, flexor 1) with mutual inhibition `a` (Matsuoka 1985):
/// the building block of every joint.
pub fn two_neuron(tau_u: f64, tau_v: f64, beta: f64, a: f64, u0: f64) -> MatsuokaNetwork {
    let nr = Neuron { tau_u, tau_v, beta };
    // The arguments of this helper are test and bench constants; `new` only fails on
    // non-finite or non-positive ones.
    MatsuokaNetwork::new(&[nr, nr], &[(0, 1, a), (1, 0, a)], u0).expect("two_neuron: time constants must be > 0 and finite")
}

/// Matsuoka's (1985, 2011) estimates for the symmetric two-neuron oscillator, with τ = T_u,
/// T = T_v, b = β and a the mutual inhibition.
pub mod theory {
    /// Oscillation condition: 1 + τ/T < a < 1 + b.
    pub fn oscillates(tau: f64, t: f64, b: f64, a: f64) -> bool {
        1.0 + tau / t < a && a < 1.0 + b
    }

    /// Natural angular frequency ω ≈ (1/T)·√(((τ + T)b − τa)/(τa)) (Matsuoka 2011).
    pub fn natural_frequency(tau: f64, t: f64, b: f64, a: f64) -> f64 {
        (((tau + t) * b - tau * a) / (tau * a)).sqrt() / t
    }
}
