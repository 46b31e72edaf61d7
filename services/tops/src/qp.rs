//! Quadratic programs: a dense KKT solve for equality-constrained QPs and a Clarabel wrapper for
//! QPs with inequalities. Both verify their own answer and report a failure as an error.
//!
//! Equality-constrained QP `min ½xᵀHx + gᵀx  s.t. Cx = d` (the Gauss–Newton steps of MTC/MCTC,
//! the minimum-variance step): the KKT system `[H Cᵀ; C 0][x; λ] = [−g; d]` is solved by dense
//! LU (nalgebra); the answer is accepted only if the KKT residual is below
//! `1e-8·(1 + ‖rhs‖∞)`.
//!
//! Clarabel 0.11 (`min ½xᵀPx + qᵀx s.t. Ax + s = b, s ∈ K`): settings default to verbose, so
//! verbosity is turned off; only P's upper triangle is passed; cones are `ZeroConeT` for the
//! equalities then `NonnegativeConeT` for `A_in x ≤ b_in`. The status must be `Solved` (a
//! primal-infeasible certificate is reported as such), and the primal residual
//! `‖Ax + s − b‖∞`, the dual residual `‖Px + q + Aᵀz‖∞`, cone membership and complementarity
//! `|sᵀz|` are recomputed here from the returned x, s, z (NOTES.md: small badly scaled QPs can
//! stall, so never trust the status alone).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT, ZeroConeT};
use nalgebra::{DMatrix, DVector};

/// Solution of an equality-constrained QP.
#[derive(Debug, Clone)]
pub struct EqQpSolution {
    pub x: DVector<f64>,
    pub lambda: DVector<f64>,
    /// ‖K·[x; λ] − rhs‖∞ of the KKT system.
    pub kkt_residual: f64,
}

/// Dense KKT solve of `min ½xᵀHx + gᵀx s.t. Cx = d` (module docs).
pub fn solve_equality_qp(h: &DMatrix<f64>, g: &DVector<f64>, c: &DMatrix<f64>, d: &DVector<f64>) -> Result<EqQpSolution, String> {
    let n = h.nrows();
    let m = c.nrows();
    if h.ncols() != n || g.len() != n || c.ncols() != n || d.len() != m {
        return Err(format!("QP dimensions: H {}x{}, g {}, C {}x{}, d {}", n, h.ncols(), g.len(), m, c.ncols(), d.len()));
    }
    let mut k = DMatrix::<f64>::zeros(n + m, n + m);
    k.view_mut((0, 0), (n, n)).copy_from(h);
    k.view_mut((n, 0), (m, n)).copy_from(c);
    k.view_mut((0, n), (n, m)).copy_from(&c.transpose());
    let mut rhs = DVector::<f64>::zeros(n + m);
    rhs.rows_mut(0, n).copy_from(&(-g));
    rhs.rows_mut(n, m).copy_from(d);
    let sol = k.clone().lu().solve(&rhs).ok_or("singular KKT matrix")?;
    let res = (&k * &sol - &rhs).amax();
    let scale = 1.0 + rhs.amax();
    if !(res <= 1e-8 * scale) || sol.iter().any(|v| !v.is_finite()) {
        return Err(format!("KKT residual {res:e} exceeds {:e}", 1e-8 * scale));
    }
    Ok(EqQpSolution { x: sol.rows(0, n).into_owned(), lambda: sol.rows(n, m).into_owned(), kkt_residual: res })
}

/// Why a Clarabel solve was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum QpFailure {
    /// Clarabel returned a (near-)certificate of primal infeasibility.
    Infeasible(String),
    /// Any other status, or our own residual check failed.
    Failed(String),
}

impl std::fmt::Display for QpFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            QpFailure::Infeasible(s) => write!(f, "infeasible ({s})"),
            QpFailure::Failed(s) => write!(f, "{s}"),
        }
    }
}

/// Solution of a Clarabel QP, with our own residuals.
#[derive(Debug, Clone)]
pub struct QpSolution {
    pub x: Vec<f64>,
    /// Multipliers of the equalities then of the inequalities (z ≥ 0 for these).
    pub z: Vec<f64>,
    pub iterations: u32,
    pub primal_residual: f64,
    pub dual_residual: f64,
    pub complementarity: f64,
}

fn dense_to_csc(a: &DMatrix<f64>, upper_only: bool) -> CscMatrix<f64> {
    let (m, n) = a.shape();
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        let rows = if upper_only { (j + 1).min(m) } else { m };
        for i in 0..rows {
            let v = a[(i, j)];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// `min ½xᵀPx + qᵀx s.t. A_eq x = b_eq, A_in x ≤ b_in` by Clarabel (module docs). `tol` is the
/// relative tolerance of our residual checks.
pub fn solve_qp_clarabel(
    p: &DMatrix<f64>,
    q: &DVector<f64>,
    a_eq: &DMatrix<f64>,
    b_eq: &DVector<f64>,
    a_in: &DMatrix<f64>,
    b_in: &DVector<f64>,
    tol: f64,
) -> Result<QpSolution, QpFailure> {
    let n = p.nrows();
    let (me, mi) = (a_eq.nrows(), a_in.nrows());
    if p.ncols() != n || q.len() != n || a_eq.ncols() != n || a_in.ncols() != n || b_eq.len() != me || b_in.len() != mi {
        return Err(QpFailure::Failed("QP dimensions do not agree".into()));
    }
    let mut a = DMatrix::<f64>::zeros(me + mi, n);
    a.view_mut((0, 0), (me, n)).copy_from(a_eq);
    a.view_mut((me, 0), (mi, n)).copy_from(a_in);
    let mut b = DVector::<f64>::zeros(me + mi);
    b.rows_mut(0, me).copy_from(b_eq);
    b.rows_mut(me, mi).copy_from(b_in);
    let pc = dense_to_csc(p, true);
    let ac = dense_to_csc(&a, false);
    let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
    if me > 0 {
        cones.push(ZeroConeT(me));
    }
    if mi > 0 {
        cones.push(NonnegativeConeT(mi));
    }
    let settings = DefaultSettings::<f64> { verbose: false, ..DefaultSettings::default() };
    let qv: Vec<f64> = q.iter().copied().collect();
    let bv: Vec<f64> = b.iter().copied().collect();
    let mut solver = DefaultSolver::new(&pc, &qv, &ac, &bv, &cones, settings).map_err(|e| QpFailure::Failed(format!("Clarabel setup: {e}")))?;
    solver.solve();
    let sol = &solver.solution;
    match sol.status {
        SolverStatus::Solved => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => return Err(QpFailure::Infeasible(format!("Clarabel status {:?}", sol.status))),
        s => return Err(QpFailure::Failed(format!("Clarabel status {s:?}"))),
    }
    let x = DVector::from_column_slice(&sol.x);
    let z = DVector::from_column_slice(&sol.z);
    let s = DVector::from_column_slice(&sol.s);
    let primal = (&a * &x + &s - &b).amax();
    let dual = (p * &x + q + a.transpose() * &z).amax();
    let mut compl = 0.0;
    let mut cone_viol = 0.0f64;
    for i in me..me + mi {
        compl += s[i] * z[i];
        cone_viol = cone_viol.max(-s[i]).max(-z[i]);
    }
    for i in 0..me {
        cone_viol = cone_viol.max(s[i].abs());
    }
    let pscale = 1.0 + b.amax() + (&a * &x).amax();
    let dscale = 1.0 + q.amax() + (p * &x).amax();
    if !(primal <= tol * pscale && dual <= tol * dscale && cone_viol <= tol * pscale && compl.abs() <= tol * pscale * dscale) {
        return Err(QpFailure::Failed(format!("Clarabel said Solved but our check failed: primal {primal:e}, dual {dual:e}, cone {cone_viol:e}, sᵀz {compl:e}")));
    }
    Ok(QpSolution { x: sol.x.clone(), z: sol.z.clone(), iterations: sol.iterations, primal_residual: primal, dual_residual: dual, complementarity: compl })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small QP solved both ways: the dense KKT and Clarabel agree, and both residual checks
    /// pass; then with a bound Clarabel's answer satisfies the KKT conditions with an active
    /// multiplier; an infeasible bound is reported as infeasible.
    #[test]
    fn dense_kkt_and_clarabel_agree_and_check_themselves() {
        let h = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0]);
        let g = DVector::from_column_slice(&[-1.0, 2.0, 0.5]);
        let c = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]);
        let d = DVector::from_column_slice(&[1.0]);
        let dense = solve_equality_qp(&h, &g, &c, &d).unwrap();
        assert!(dense.kkt_residual < 1e-12);
        assert!(((&c * &dense.x)[0] - 1.0).abs() < 1e-12);
        let none = DMatrix::<f64>::zeros(0, 3);
        let nb = DVector::<f64>::zeros(0);
        let cl = solve_qp_clarabel(&h, &g, &c, &d, &none, &nb, 1e-7).unwrap();
        for i in 0..3 {
            assert!((cl.x[i] - dense.x[i]).abs() < 1e-6, "x[{i}]");
        }
        // Bound x0 <= 0.1 (active: the unconstrained x0 is larger).
        assert!(dense.x[0] > 0.1);
        let ai = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
        let bi = DVector::from_column_slice(&[0.1]);
        let cl = solve_qp_clarabel(&h, &g, &c, &d, &ai, &bi, 1e-7).unwrap();
        assert!((cl.x[0] - 0.1).abs() < 1e-6);
        assert!(cl.z[1] > 1e-3, "active bound has a positive multiplier");
        assert!(cl.primal_residual < 1e-7 && cl.dual_residual < 1e-6);
        // x0 <= −10 together with x1, x2 <= 1 and x0+x1+x2 = 1 is infeasible.
        let ai = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        let bi = DVector::from_column_slice(&[-10.0, 1.0, 1.0]);
        match solve_qp_clarabel(&h, &g, &c, &d, &ai, &bi, 1e-7) {
            Err(QpFailure::Infeasible(_)) => {}
            other => panic!("expected infeasible, got {other:?}"),
        }
        // A singular KKT system is an error, not a solution.
        let c2 = DMatrix::from_row_slice(2, 3, &[1.0, 1.0, 1.0, 2.0, 2.0, 2.0]);
        let d2 = DVector::from_column_slice(&[1.0, 3.0]);
        assert!(solve_equality_qp(&h, &g, &c2, &d2).is_err());
    }
}
