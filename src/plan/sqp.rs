//! Trust-region SQP with an ℓ1 exact-penalty merit (in the style of
//! TrajOpt), each convex subproblem solved by Clarabel.
//!
//! The problem: minimise a quadratic cost f(x) = ½xᵀHx + cᵀx + f₀ (H
//! constant, PSD) subject to nonlinear equalities h(x) = 0, inequalities
//! g(x) ≤ 0, second-order cones ‖v(x)‖ ≤ r, and bounds lo ≤ x ≤ hi (kept
//! hard: they are linear). Merit: φ(x) = f(x) + μ(Σ|h| + Σ max(0, g) +
//! Σ max(0, ‖v‖ − r)). Each iteration linearises the constraints, solves
//! the QP model of the merit inside a box trust region (slack variables make
//! it always feasible), accepts the step when the true merit improvement is
//! at least `improve_ratio` of the model's, and grows or shrinks the trust
//! region. When the merit stops improving with constraints still violated
//! the penalty μ grows. Once the largest violation is below 0.1, a step is
//! first tried as a Newton step on the equalities alone (their KKT system
//! solved by sparse LDLᵀ): when it respects the bounds, trust region,
//! inequalities and cones it *is* the QP's solution. Otherwise the QP with
//! the equalities imposed exactly (no slacks) is solved by Clarabel, and the
//! slack QP is the fallback when that is infeasible inside the trust region.
//! Exact equalities converge quadratically on the constraints, so the final
//! violation reaches `constraint_tol`. A rejected step gets one
//! second-order correction (against the Maratos effect) before the trust
//! region shrinks. With the problem's Lagrangian curvature (see
//! [`Problem::curvature`]) the iteration converges superlinearly.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// Identifies a constraint row for reporting: its family and node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Tag {
    pub family: u16,
    pub node: u32,
}

/// Sparse rows (constraint values with their gradients).
#[derive(Debug, Clone, Default)]
pub struct Rows {
    pub value: Vec<f64>,
    pub tag: Vec<Tag>,
    start: Vec<usize>,
    pub col: Vec<usize>,
    pub val: Vec<f64>,
}

impl Rows {
    pub fn clear(&mut self) {
        self.value.clear();
        self.tag.clear();
        self.start.clear();
        self.col.clear();
        self.val.clear();
    }
    pub fn len(&self) -> usize {
        self.value.len()
    }
    pub fn is_empty(&self) -> bool {
        self.value.is_empty()
    }
    /// Add a row with value `value` and gradient entries (column, value).
    pub fn push(&mut self, value: f64, tag: Tag, entries: impl IntoIterator<Item = (usize, f64)>) {
        self.value.push(value);
        self.tag.push(tag);
        self.start.push(self.col.len());
        for (c, v) in entries {
            self.col.push(c);
            self.val.push(v);
        }
    }
    /// Gradient entries of row i.
    pub fn entries(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let end = self.start.get(i + 1).copied().unwrap_or(self.col.len());
        (self.start[i]..end).map(move |k| (self.col[k], self.val[k]))
    }
}

/// One second-order cone ‖v(x)‖ ≤ radius, v's rows linearised.
#[derive(Debug, Clone)]
pub struct Cone {
    pub radius: f64,
    pub tag: Tag,
    /// Rows of v (value and gradient).
    pub rows: Rows,
}

/// Constraint values (and gradients) at a point.
#[derive(Debug, Clone, Default)]
pub struct Constraints {
    /// h(x) = 0.
    pub eq: Rows,
    /// g(x) ≤ 0.
    pub ineq: Rows,
    /// ‖v(x)‖ ≤ r.
    pub cones: Vec<Cone>,
}

impl Constraints {
    pub fn clear(&mut self) {
        self.eq.clear();
        self.ineq.clear();
        self.cones.clear();
    }

    /// ℓ1 violation: Σ|h| + Σ max(0, g) + Σ max(0, ‖v‖ − r).
    pub fn l1_violation(&self) -> f64 {
        self.eq.value.iter().map(|v| v.abs()).sum::<f64>()
            + self.ineq.value.iter().map(|v| v.max(0.0)).sum::<f64>()
            + self.cones.iter().map(cone_violation).sum::<f64>()
    }

    /// Largest single violation.
    pub fn max_violation(&self) -> f64 {
        let e = self.eq.value.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let i = self.ineq.value.iter().fold(0.0f64, |m, v| m.max(*v));
        let c = self.cones.iter().map(cone_violation).fold(0.0f64, f64::max);
        e.max(i).max(c)
    }

    /// Violation of every row by tag (equalities |h|, inequalities max(0,g),
    /// cones max(0, ‖v‖ − r)).
    pub fn violations(&self) -> Vec<(Tag, f64)> {
        let mut out: Vec<(Tag, f64)> = Vec::new();
        out.extend(
            self.eq
                .tag
                .iter()
                .zip(&self.eq.value)
                .map(|(t, v)| (*t, v.abs())),
        );
        out.extend(
            self.ineq
                .tag
                .iter()
                .zip(&self.ineq.value)
                .map(|(t, v)| (*t, v.max(0.0))),
        );
        out.extend(self.cones.iter().map(|c| (c.tag, cone_violation(c))));
        out
    }
}

fn cone_violation(c: &Cone) -> f64 {
    let n = c.rows.value.iter().map(|v| v * v).sum::<f64>().sqrt();
    (n - c.radius).max(0.0)
}

/// A nonlinear program with a quadratic cost.
pub trait Problem {
    /// Number of variables.
    fn dim(&self) -> usize;
    /// Upper triangle of the constant cost Hessian H as (row, col, value)
    /// triplets (row ≤ col), duplicates summed.
    fn hessian(&self) -> Vec<(usize, usize, f64)>;
    /// Cost f(x).
    fn cost(&mut self, x: &[f64]) -> f64;
    /// Cost gradient ∇f(x) into `g`.
    fn gradient(&mut self, x: &[f64], g: &mut [f64]);
    /// Variable bounds (lo, hi).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// Constraint values at x, with gradients when `jacobian` is true.
    fn constraints(&mut self, x: &[f64], jacobian: bool, out: &mut Constraints);
    /// Upper triangle (row ≤ col) of a positive semidefinite approximation
    /// of the constraint curvature Σ λᵢ∇²cᵢ(x) for the multipliers `m`, one
    /// per row of `con` (the constraints at x, as the SQP just evaluated
    /// them). The Lagrangian Hessian is H + this. Default: none
    /// (Gauss-Newton-like SQP, linear convergence on optimality).
    fn curvature(
        &mut self,
        _x: &[f64],
        _con: &Constraints,
        _m: &Multipliers,
    ) -> Vec<(usize, usize, f64)> {
        Vec::new()
    }
}

/// Constraint multipliers from the last QP, in the order of [`Constraints`]:
/// the Lagrangian is f + Σ eqᵢ hᵢ + Σ ineqᵢ gᵢ + Σ coneₖ · vₖ.
#[derive(Debug, Clone, Default)]
pub struct Multipliers {
    pub eq: Vec<f64>,
    pub ineq: Vec<f64>,
    pub cone: Vec<Vec<f64>>,
}

impl Multipliers {
    fn zeros(con: &Constraints) -> Self {
        Self {
            eq: vec![0.0; con.eq.len()],
            ineq: vec![0.0; con.ineq.len()],
            cone: con.cones.iter().map(|c| vec![0.0; c.rows.len()]).collect(),
        }
    }

    /// Read the multipliers from Clarabel's duals z (layout of `build_qp`).
    fn from_duals(con: &Constraints, hard_eq: bool, n: usize, z: &[f64]) -> Self {
        let mut m = Self::zeros(con);
        let mut row = 0;
        if hard_eq {
            for i in 0..con.eq.len() {
                m.eq[i] = z[row];
                row += 1;
            }
        } else {
            for i in 0..con.eq.len() {
                m.eq[i] = z[row] - z[row + 1];
                row += 2;
            }
        }
        for i in 0..con.ineq.len() {
            m.ineq[i] = z[row];
            row += 2;
        }
        row += con.cones.len() + 2 * n;
        for (k, c) in con.cones.iter().enumerate() {
            row += 1;
            for i in 0..c.rows.len() {
                m.cone[k][i] = -z[row];
                row += 1;
            }
        }
        m
    }
}

/// SQP settings (TrajOpt's defaults where they exist).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// Accept a step when true/model merit improvement ≥ this (0.25).
    pub improve_ratio: f64,
    /// Trust region shrink factor on a rejected step (0.1).
    pub shrink: f64,
    /// Trust region expand factor on an accepted step (1.5).
    pub expand: f64,
    /// Initial trust region half-width, variable units (0.2 rad).
    pub trust_radius: f64,
    /// Stop shrinking below this trust radius (1e-6).
    pub min_trust_radius: f64,
    /// Initial penalty μ (100: above the closed chain's multipliers on NAO,
    /// which saves a round of penalty increase).
    pub penalty: f64,
    /// Penalty growth factor while constraints are violated (10).
    pub penalty_increase: f64,
    /// Give up (infeasible) when μ would exceed this (1e6).
    pub max_penalty: f64,
    /// Largest allowed single-row constraint violation at convergence (1e-8).
    pub constraint_tol: f64,
    /// Converged when the model improvement is below this, absolute (1e-12):
    /// the cost is then within ~this of a local optimum and x within ~√ of it.
    pub min_model_improve: f64,
    /// Converged (once feasible) when an accepted step improves the merit by
    /// less than this fraction (1e-7: the cost is then settled far below
    /// 1e-5 relative, as the improvements shrink quadratically).
    pub min_approx_improve_frac: f64,
    /// Converged when the step's largest component is below this (1e-9).
    pub min_step: f64,
    /// Maximum QP solves in total (200).
    pub max_iterations: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            improve_ratio: 0.25,
            shrink: 0.1,
            expand: 1.5,
            trust_radius: 0.2,
            min_trust_radius: 1e-6,
            penalty: 100.0,
            penalty_increase: 10.0,
            max_penalty: 1e6,
            constraint_tol: 1e-8,
            min_model_improve: 1e-12,
            min_approx_improve_frac: 1e-7,
            min_step: 1e-9,
            max_iterations: 200,
        }
    }
}

impl Settings {
    /// Check every value is in range; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("solver.{name} must be > 0, got {v}"))
            }
        };
        if !(self.improve_ratio > 0.0 && self.improve_ratio < 1.0) {
            return Err(format!(
                "solver.improve_ratio must be in (0, 1), got {}",
                self.improve_ratio
            ));
        }
        if !(self.shrink > 0.0 && self.shrink < 1.0) {
            return Err(format!(
                "solver.shrink must be in (0, 1), got {}",
                self.shrink
            ));
        }
        if !(self.expand >= 1.0 && self.expand.is_finite()) {
            return Err(format!("solver.expand must be >= 1, got {}", self.expand));
        }
        if !(self.penalty_increase > 1.0 && self.penalty_increase.is_finite()) {
            return Err(format!(
                "solver.penalty_increase must be > 1, got {}",
                self.penalty_increase
            ));
        }
        pos("trust_radius", self.trust_radius)?;
        pos("min_trust_radius", self.min_trust_radius)?;
        pos("penalty", self.penalty)?;
        pos("max_penalty", self.max_penalty)?;
        pos("constraint_tol", self.constraint_tol)?;
        pos("min_model_improve", self.min_model_improve)?;
        pos("min_approx_improve_frac", self.min_approx_improve_frac)?;
        pos("min_step", self.min_step)?;
        if self.max_iterations == 0 {
            return Err("solver.max_iterations must be >= 1".into());
        }
        Ok(())
    }
}

/// How the SQP ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Constraints within tolerance and no further merit improvement.
    Converged,
    /// The penalty reached its maximum with constraints still violated.
    Infeasible,
    /// Ran out of QP solves.
    IterationLimit,
}

/// One SQP iteration, for progress output.
#[derive(Debug, Clone, Copy)]
pub struct IterationInfo {
    pub iteration: usize,
    pub merit: f64,
    pub cost: f64,
    pub violation: f64,
    pub trust_radius: f64,
    pub penalty: f64,
    pub accepted: bool,
}

/// Result of a solve.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub status: Status,
    pub x: Vec<f64>,
    pub cost: f64,
    /// Largest single-row violation at x.
    pub max_violation: f64,
    /// Every row's violation at x.
    pub violations: Vec<(Tag, f64)>,
    /// QP solves done.
    pub iterations: usize,
    pub penalty: f64,
}

/// The QP model built from a linearisation.
struct Qp {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    n: usize,
}

fn clarabel_settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false,
        tol_gap_abs: 1e-11,
        tol_gap_rel: 1e-11,
        tol_feas: 1e-11,
        tol_ktratio: 1e-9,
        max_iter: 100,
        ..DefaultSettings::default()
    }
}

/// Build the merit-model QP over z = [p, t_eq, t_in, t_cone]. With `hard_eq`
/// the equalities are imposed exactly (ZeroCone) and have no slacks.
#[allow(clippy::too_many_arguments)]
fn build_qp(
    hess: &[(usize, usize, f64)],
    grad: &[f64],
    con: &Constraints,
    lo: &[f64],
    hi: &[f64],
    penalty: f64,
    hard_eq: bool,
) -> Qp {
    let n = grad.len();
    let me = if hard_eq { 0 } else { con.eq.len() };
    let mi = con.ineq.len();
    let mc = con.cones.len();
    let nz = n + me + mi + mc;
    let (pi, pj, pv): (Vec<_>, Vec<_>, Vec<_>) = {
        let mut pi = Vec::with_capacity(hess.len());
        let mut pj = Vec::with_capacity(hess.len());
        let mut pv = Vec::with_capacity(hess.len());
        for &(r, c, v) in hess {
            pi.push(r);
            pj.push(c);
            pv.push(v);
        }
        (pi, pj, pv)
    };
    let p = CscMatrix::new_from_triplets(nz, nz, pi, pj, pv);
    let mut q = Vec::with_capacity(nz);
    q.extend_from_slice(grad);
    q.resize(nz, penalty);

    let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = Vec::new();
    let mut row = 0usize;
    let mut cones = Vec::new();
    let push = |r: usize,
                c: usize,
                v: f64,
                ai: &mut Vec<usize>,
                aj: &mut Vec<usize>,
                av: &mut Vec<f64>| {
        ai.push(r);
        aj.push(c);
        av.push(v);
    };
    if hard_eq && !con.eq.is_empty() {
        // s = -h - J p = 0
        for i in 0..con.eq.len() {
            for (c, v) in con.eq.entries(i) {
                push(row, c, v, &mut ai, &mut aj, &mut av);
            }
            b.push(-con.eq.value[i]);
            row += 1;
        }
        cones.push(SupportedConeT::ZeroConeT(con.eq.len()));
    }
    let nonneg_start = row;
    if !hard_eq {
        for i in 0..con.eq.len() {
            let t = n + i;
            // -h - J p + t >= 0
            for (c, v) in con.eq.entries(i) {
                push(row, c, v, &mut ai, &mut aj, &mut av);
            }
            push(row, t, -1.0, &mut ai, &mut aj, &mut av);
            b.push(-con.eq.value[i]);
            row += 1;
            // h + J p + t >= 0
            for (c, v) in con.eq.entries(i) {
                push(row, c, -v, &mut ai, &mut aj, &mut av);
            }
            push(row, t, -1.0, &mut ai, &mut aj, &mut av);
            b.push(con.eq.value[i]);
            row += 1;
        }
    }
    for i in 0..mi {
        let t = n + me + i;
        // -g - G p + t >= 0
        for (c, v) in con.ineq.entries(i) {
            push(row, c, v, &mut ai, &mut aj, &mut av);
        }
        push(row, t, -1.0, &mut ai, &mut aj, &mut av);
        b.push(-con.ineq.value[i]);
        row += 1;
        push(row, t, -1.0, &mut ai, &mut aj, &mut av);
        b.push(0.0);
        row += 1;
    }
    for k in 0..mc {
        let t = n + me + mi + k;
        push(row, t, -1.0, &mut ai, &mut aj, &mut av);
        b.push(0.0);
        row += 1;
    }
    for j in 0..n {
        push(row, j, 1.0, &mut ai, &mut aj, &mut av);
        b.push(hi[j]);
        row += 1;
        push(row, j, -1.0, &mut ai, &mut aj, &mut av);
        b.push(-lo[j]);
        row += 1;
    }
    cones.push(SupportedConeT::NonnegativeConeT(row - nonneg_start));
    for (k, cone) in con.cones.iter().enumerate() {
        let t = n + me + mi + k;
        // [r + t; v + J p] in SOC
        push(row, t, -1.0, &mut ai, &mut aj, &mut av);
        b.push(cone.radius);
        row += 1;
        for i in 0..cone.rows.len() {
            for (c, v) in cone.rows.entries(i) {
                push(row, c, -v, &mut ai, &mut aj, &mut av);
            }
            b.push(cone.rows.value[i]);
            row += 1;
        }
        cones.push(SupportedConeT::SecondOrderConeT(1 + cone.rows.len()));
    }
    let a = CscMatrix::new_from_triplets(row, nz, ai, aj, av);
    Qp {
        p,
        q,
        a,
        b,
        cones,
        n,
    }
}

/// Solve the QP; returns the step p (first n entries) and the duals z, or
/// None on failure.
fn solve_qp(qp: &Qp) -> Option<(Vec<f64>, Vec<f64>)> {
    let mut solver =
        DefaultSolver::new(&qp.p, &qp.q, &qp.a, &qp.b, &qp.cones, clarabel_settings()).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Some((
            solver.solution.x[..qp.n].to_vec(),
            std::mem::take(&mut solver.solution.z),
        )),
        _ => None,
    }
}

/// The linearisation at x with its values replaced by c(x + p) − J p (the
/// second-order-correction model).
fn shift_linearisation(con: &Constraints, trial: &Constraints, p: &[f64]) -> Constraints {
    let jp = |rows: &Rows, i: usize| rows.entries(i).map(|(c, v)| v * p[c]).sum::<f64>();
    let mut out = con.clone();
    if trial.eq.len() != con.eq.len()
        || trial.ineq.len() != con.ineq.len()
        || trial.cones.len() != con.cones.len()
    {
        return out; // the active set changed: no correction
    }
    for i in 0..con.eq.len() {
        out.eq.value[i] = trial.eq.value[i] - jp(&con.eq, i);
    }
    for i in 0..con.ineq.len() {
        out.ineq.value[i] = trial.ineq.value[i] - jp(&con.ineq, i);
    }
    for (k, c) in con.cones.iter().enumerate() {
        if trial.cones[k].rows.len() != c.rows.len() {
            return con.clone();
        }
        for i in 0..c.rows.len() {
            out.cones[k].rows.value[i] = trial.cones[k].rows.value[i] - jp(&c.rows, i);
        }
    }
    out
}

/// The QP with the linearised equalities only (no bounds, inequalities or
/// cones): min ½pᵀHp + gᵀp s.t. h + Jp = 0, i.e. one Newton step, solved
/// directly from its KKT system [H Jᵀ; J 0][p; λ] = [−g; −h] by a sparse
/// LDLᵀ (Clarabel's QDLDL, with a small static regularisation removed again
/// by iterative refinement). Returns (p, λ), or None when the system is
/// singular or the refined residual stays large.
fn solve_equality_qp(
    hess: &[(usize, usize, f64)],
    grad: &[f64],
    con: &Constraints,
) -> Option<(Vec<f64>, Vec<f64>)> {
    use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettings};
    const DELTA: f64 = 1e-9;
    let n = grad.len();
    let m = con.eq.len();
    let dim = n + m;
    // Upper triangle of K (regularised): H (+0 on its diagonal so every
    // diagonal entry exists), Jᵀ above the −δI block.
    let (mut ki, mut kj, mut kv) = (Vec::new(), Vec::new(), Vec::new());
    for &(r, c, v) in hess {
        ki.push(r);
        kj.push(c);
        kv.push(v);
    }
    for j in 0..n {
        ki.push(j);
        kj.push(j);
        kv.push(0.0);
    }
    for i in 0..m {
        for (c, v) in con.eq.entries(i) {
            ki.push(c);
            kj.push(n + i);
            kv.push(v);
        }
        ki.push(n + i);
        kj.push(n + i);
        kv.push(-DELTA);
    }
    let k = CscMatrix::new_from_triplets(dim, dim, ki.clone(), kj.clone(), kv.clone());
    let settings = QDLDLSettings {
        Dsigns: Some((0..dim).map(|i| if i < n { 1 } else { -1 }).collect()),
        ..QDLDLSettings::default()
    };
    let mut ldl = QDLDLFactorisation::new(&k, Some(settings)).ok()?;
    let mut rhs: Vec<f64> = grad.iter().map(|g| -g).collect();
    rhs.extend(con.eq.value.iter().map(|h| -h));
    // K without the regularisation, as a symmetric product from the upper
    // triangle, for the refinement residual.
    let apply = |x: &[f64], out: &mut [f64]| {
        out.fill(0.0);
        for ((&r, &c), &v) in ki.iter().zip(&kj).zip(&kv) {
            let v = if r == c && r >= n { 0.0 } else { v };
            out[r] += v * x[c];
            if r != c {
                out[c] += v * x[r];
            }
        }
    };
    let mut x = rhs.clone();
    ldl.solve(&mut x);
    let mut kx = vec![0.0; dim];
    let scale = rhs.iter().fold(1.0f64, |a, b| a.max(b.abs()));
    for _ in 0..5 {
        apply(&x, &mut kx);
        let mut r: Vec<f64> = rhs.iter().zip(&kx).map(|(a, b)| a - b).collect();
        let err = r.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        if err <= 1e-13 * scale {
            break;
        }
        ldl.solve(&mut r);
        for (xi, ri) in x.iter_mut().zip(&r) {
            *xi += ri;
        }
    }
    apply(&x, &mut kx);
    let err = rhs
        .iter()
        .zip(&kx)
        .fold(0.0f64, |a, (r, k)| a.max((r - k).abs()));
    if !x.iter().all(|v| v.is_finite()) || err > 1e-9 * scale {
        return None;
    }
    let lambda = x.split_off(n);
    Some((x, lambda))
}

/// Whether step p keeps the linearised inequalities and cones satisfied and
/// stays inside the bounds (then the equality-only QP solved the full QP).
fn step_respects_inequalities(con: &Constraints, p: &[f64], lo: &[f64], hi: &[f64]) -> bool {
    let lin =
        |rows: &Rows, i: usize| rows.value[i] + rows.entries(i).map(|(c, v)| v * p[c]).sum::<f64>();
    p.iter()
        .zip(lo.iter().zip(hi))
        .all(|(v, (l, h))| *v >= *l && *v <= *h)
        && (0..con.ineq.len()).all(|i| lin(&con.ineq, i) <= 0.0)
        && con.cones.iter().all(|c| {
            (0..c.rows.len())
                .map(|i| lin(&c.rows, i).powi(2))
                .sum::<f64>()
                .sqrt()
                <= c.radius
        })
}

/// Linearised (model) ℓ1 violation after step p.
fn model_violation(con: &Constraints, p: &[f64]) -> f64 {
    let lin =
        |rows: &Rows, i: usize| rows.value[i] + rows.entries(i).map(|(c, v)| v * p[c]).sum::<f64>();
    let mut s = 0.0;
    for i in 0..con.eq.len() {
        s += lin(&con.eq, i).abs();
    }
    for i in 0..con.ineq.len() {
        s += lin(&con.ineq, i).max(0.0);
    }
    for c in &con.cones {
        let n = (0..c.rows.len())
            .map(|i| lin(&c.rows, i).powi(2))
            .sum::<f64>()
            .sqrt();
        s += (n - c.radius).max(0.0);
    }
    s
}

fn quad(hess: &[(usize, usize, f64)], p: &[f64]) -> f64 {
    // ½ pᵀHp from the upper triangle.
    let mut s = 0.0;
    for &(r, c, v) in hess {
        if r == c {
            s += 0.5 * v * p[r] * p[r];
        } else {
            s += v * p[r] * p[c];
        }
    }
    s
}

/// Solve `problem` from `x0` (clamped into the bounds).
pub fn solve(
    problem: &mut dyn Problem,
    x0: &[f64],
    settings: &Settings,
    mut progress: impl FnMut(&IterationInfo),
) -> Outcome {
    let n = problem.dim();
    let cost_hess = problem.hessian();
    let mut hess = cost_hess.clone();
    let mut multipliers: Option<Multipliers> = None;
    let (lo_x, hi_x) = problem.bounds();
    let mut x: Vec<f64> = x0
        .iter()
        .zip(lo_x.iter().zip(&hi_x))
        .map(|(&v, (&l, &h))| v.clamp(l, h))
        .collect();
    let mut con = Constraints::default();
    let mut trial = Constraints::default();
    if n == 0 {
        // Nothing to optimise: report the constraints as they are.
        problem.constraints(&x, false, &mut con);
        let max_violation = con.max_violation();
        return Outcome {
            status: if max_violation <= settings.constraint_tol {
                Status::Converged
            } else {
                Status::Infeasible
            },
            max_violation,
            violations: con.violations(),
            cost: problem.cost(&x),
            x,
            iterations: 0,
            penalty: settings.penalty,
        };
    }
    let mut grad = vec![0.0; n];
    let mut penalty = settings.penalty;
    let mut radius = settings.trust_radius;
    let mut iterations = 0usize;
    let mut status = Status::IterationLimit;

    'outer: loop {
        // Inner loop: minimise the merit at fixed penalty.
        loop {
            problem.constraints(&x, true, &mut con);
            problem.gradient(&x, &mut grad);
            hess.clear();
            hess.extend_from_slice(&cost_hess);
            if let Some(m) = &multipliers
                && m.eq.len() == con.eq.len()
                && m.ineq.len() == con.ineq.len()
                && m.cone.len() == con.cones.len()
            {
                hess.extend(problem.curvature(&x, &con, m));
            }
            let cost = problem.cost(&x);
            let viol = con.l1_violation();
            let merit = cost + penalty * viol;
            let near_feasible = con.max_violation() < 1e-1;
            let mut improved = false;
            loop {
                if iterations >= settings.max_iterations {
                    break 'outer;
                }
                let lo: Vec<f64> = (0..n).map(|j| (lo_x[j] - x[j]).max(-radius)).collect();
                let hi: Vec<f64> = (0..n).map(|j| (hi_x[j] - x[j]).min(radius)).collect();
                iterations += 1;
                // Near feasibility try exact equalities first (fast, quadratic
                // convergence on h); fall back to slacks when infeasible.
                let mut step = None;
                if near_feasible {
                    // Newton step first: equalities only (one KKT system); it is
                    // the QP's solution whenever it leaves every inequality,
                    // cone and bound inactive — the common case near the end.
                    step = solve_equality_qp(&hess, &grad, &con)
                        .filter(|(p, _)| step_respects_inequalities(&con, p, &lo, &hi))
                        .map(|(p, z)| {
                            let mut m = Multipliers::zeros(&con);
                            m.eq.copy_from_slice(&z[..con.eq.len()]);
                            (p, m)
                        });
                }
                if near_feasible && step.is_none() {
                    step = solve_qp(&build_qp(&hess, &grad, &con, &lo, &hi, penalty, true))
                        .map(|(p, z)| (p, Multipliers::from_duals(&con, true, n, &z)));
                }
                if step.is_none() {
                    step = solve_qp(&build_qp(&hess, &grad, &con, &lo, &hi, penalty, false))
                        .map(|(p, z)| (p, Multipliers::from_duals(&con, false, n, &z)));
                }
                let Some((p, m)) = step else {
                    radius *= settings.shrink;
                    if radius < settings.min_trust_radius {
                        break;
                    }
                    continue;
                };
                let gp: f64 = grad.iter().zip(&p).map(|(a, b)| a * b).sum();
                let model_merit = cost + gp + quad(&hess, &p) + penalty * model_violation(&con, &p);
                let model_improve = merit - model_merit;
                let step_max = p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                if model_improve < settings.min_model_improve || step_max < settings.min_step {
                    progress(&IterationInfo {
                        iteration: iterations,
                        merit,
                        cost,
                        violation: con.max_violation(),
                        trust_radius: radius,
                        penalty,
                        accepted: false,
                    });
                    break;
                }
                let mut xn: Vec<f64> = x.iter().zip(&p).map(|(a, b)| a + b).collect();
                problem.constraints(&xn, false, &mut trial);
                let mut new_cost = problem.cost(&xn);
                let mut new_merit = new_cost + penalty * trial.l1_violation();
                let mut true_improve = merit - new_merit;
                let mut accepted = true_improve / model_improve > settings.improve_ratio;
                if !accepted {
                    // Second-order correction (against the Maratos effect): keep
                    // the Jacobian, shift the linearisation to the trial point's
                    // constraint values, h(x+p) − J p, and re-solve.
                    let shifted = shift_linearisation(&con, &trial, &p);
                    let hard = shifted.max_violation() < 1e-3;
                    let soc = solve_qp(&build_qp(&hess, &grad, &shifted, &lo, &hi, penalty, hard))
                        .or_else(|| {
                            solve_qp(&build_qp(&hess, &grad, &shifted, &lo, &hi, penalty, false))
                        });
                    if let Some((pc, _)) = soc {
                        let xc: Vec<f64> = x.iter().zip(&pc).map(|(a, b)| a + b).collect();
                        let mut trial_c = Constraints::default();
                        problem.constraints(&xc, false, &mut trial_c);
                        let cost_c = problem.cost(&xc);
                        let merit_c = cost_c + penalty * trial_c.l1_violation();
                        if (merit - merit_c) / model_improve > settings.improve_ratio {
                            xn = xc;
                            trial = trial_c;
                            new_cost = cost_c;
                            new_merit = merit_c;
                            true_improve = merit - merit_c;
                            accepted = true;
                        }
                    }
                }
                progress(&IterationInfo {
                    iteration: iterations,
                    merit: if accepted { new_merit } else { merit },
                    cost: if accepted { new_cost } else { cost },
                    violation: if accepted {
                        trial.max_violation()
                    } else {
                        con.max_violation()
                    },
                    trust_radius: radius,
                    penalty,
                    accepted,
                });
                if accepted {
                    x = xn;
                    multipliers = Some(m);
                    radius = (radius * settings.expand).min(1e3);
                    improved = true_improve
                        > settings.min_approx_improve_frac * merit.abs().max(1e-12)
                        || trial.max_violation() > settings.constraint_tol;
                    break;
                }
                radius *= settings.shrink;
                if radius < settings.min_trust_radius {
                    break;
                }
            }
            if !improved {
                break;
            }
            // Keep the trust region from collapsing for the next linearisation.
            radius = radius.max(settings.min_trust_radius * 10.0);
        }
        problem.constraints(&x, false, &mut con);
        if con.max_violation() <= settings.constraint_tol {
            status = Status::Converged;
            break;
        }
        if penalty * settings.penalty_increase > settings.max_penalty {
            status = Status::Infeasible;
            break;
        }
        penalty *= settings.penalty_increase;
        radius = settings.trust_radius;
    }
    problem.constraints(&x, false, &mut con);
    let cost = problem.cost(&x);
    Outcome {
        status,
        max_violation: con.max_violation(),
        violations: con.violations(),
        x,
        cost,
        iterations,
        penalty,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min (x-2)² + (y-1)² s.t. x² + y² = 1: the closest point of the unit
    /// circle to (2, 1) is (2, 1)/√5, cost (√5 − 1)².
    struct Circle;
    impl Problem for Circle {
        fn dim(&self) -> usize {
            2
        }
        fn hessian(&self) -> Vec<(usize, usize, f64)> {
            vec![(0, 0, 2.0), (1, 1, 2.0)]
        }
        fn cost(&mut self, x: &[f64]) -> f64 {
            (x[0] - 2.0).powi(2) + (x[1] - 1.0).powi(2)
        }
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
            g[0] = 2.0 * (x[0] - 2.0);
            g[1] = 2.0 * (x[1] - 1.0);
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-10.0; 2], vec![10.0; 2])
        }
        fn constraints(&mut self, x: &[f64], _jac: bool, out: &mut Constraints) {
            out.clear();
            let tag = Tag { family: 0, node: 0 };
            out.eq.push(
                x[0] * x[0] + x[1] * x[1] - 1.0,
                tag,
                [(0, 2.0 * x[0]), (1, 2.0 * x[1])],
            );
        }
        fn curvature(
            &mut self,
            _x: &[f64],
            _con: &Constraints,
            m: &Multipliers,
        ) -> Vec<(usize, usize, f64)> {
            // λ∇²h = 2λI, projected onto the PSD cone.
            let c = (2.0 * m.eq[0]).max(0.0);
            vec![(0, 0, c), (1, 1, c)]
        }
    }

    #[test]
    fn circle_projection_reaches_closed_form() {
        let out = solve(&mut Circle, &[0.0, -1.0], &Settings::default(), |_| {});
        assert_eq!(out.status, Status::Converged);
        let s = 5f64.sqrt();
        // Stopping on a model improvement below 1e-12 leaves x within ~1e-6
        // (the cost is flat to second order along the circle) and the cost
        // within ~1e-12.
        assert!(
            (out.x[0] - 2.0 / s).abs() < 1e-6 && (out.x[1] - 1.0 / s).abs() < 1e-6,
            "{:?}",
            out.x
        );
        assert!((out.cost - (s - 1.0).powi(2)).abs() < 1e-10);
        assert!(out.max_violation <= 1e-8);
    }

    /// min x² + y² s.t. x + y ≥ 1 (g = 1 − x − y ≤ 0), y ≤ 0.2 by bound:
    /// optimum (0.8, 0.2), cost 0.68.
    struct HalfPlane;
    impl Problem for HalfPlane {
        fn dim(&self) -> usize {
            2
        }
        fn hessian(&self) -> Vec<(usize, usize, f64)> {
            vec![(0, 0, 2.0), (1, 1, 2.0)]
        }
        fn cost(&mut self, x: &[f64]) -> f64 {
            x[0] * x[0] + x[1] * x[1]
        }
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
            g[0] = 2.0 * x[0];
            g[1] = 2.0 * x[1];
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-10.0, -10.0], vec![10.0, 0.2])
        }
        fn constraints(&mut self, x: &[f64], _jac: bool, out: &mut Constraints) {
            out.clear();
            let tag = Tag { family: 1, node: 0 };
            out.ineq
                .push(1.0 - x[0] - x[1], tag, [(0, -1.0), (1, -1.0)]);
        }
    }

    #[test]
    fn inequality_and_bound_reach_closed_form() {
        let out = solve(&mut HalfPlane, &[-1.0, -1.0], &Settings::default(), |_| {});
        assert_eq!(out.status, Status::Converged);
        assert!(
            (out.x[0] - 0.8).abs() < 1e-7 && (out.x[1] - 0.2).abs() < 1e-7,
            "{:?}",
            out.x
        );
        assert!((out.cost - 0.68).abs() < 1e-7);
    }

    /// min (x-3)² + (y-4)² s.t. ‖(x, y)‖ ≤ 1 (a cone): optimum (0.6, 0.8),
    /// cost 16.
    struct Disk;
    impl Problem for Disk {
        fn dim(&self) -> usize {
            2
        }
        fn hessian(&self) -> Vec<(usize, usize, f64)> {
            vec![(0, 0, 2.0), (1, 1, 2.0)]
        }
        fn cost(&mut self, x: &[f64]) -> f64 {
            (x[0] - 3.0).powi(2) + (x[1] - 4.0).powi(2)
        }
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
            g[0] = 2.0 * (x[0] - 3.0);
            g[1] = 2.0 * (x[1] - 4.0);
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-10.0; 2], vec![10.0; 2])
        }
        fn constraints(&mut self, x: &[f64], _jac: bool, out: &mut Constraints) {
            out.clear();
            let tag = Tag { family: 2, node: 0 };
            let mut rows = Rows::default();
            rows.push(x[0], tag, [(0, 1.0)]);
            rows.push(x[1], tag, [(1, 1.0)]);
            out.cones.push(Cone {
                radius: 1.0,
                tag,
                rows,
            });
        }
    }

    #[test]
    fn cone_constraint_reaches_closed_form() {
        let out = solve(&mut Disk, &[0.0, 0.0], &Settings::default(), |_| {});
        assert_eq!(out.status, Status::Converged);
        // The cost is flat to second order along the circle at the optimum,
        // so x is only as exact as the square root of the QP's gap (1e-11):
        // tolerance 1e-6 on x, 1e-9 on the cost.
        assert!(
            (out.x[0] - 0.6).abs() < 1e-6 && (out.x[1] - 0.8).abs() < 1e-6,
            "{:?}",
            out.x
        );
        assert!((out.cost - 16.0).abs() < 1e-9);
    }

    /// x² = −1 has no solution: reported infeasible, not converged.
    struct Impossible;
    impl Problem for Impossible {
        fn dim(&self) -> usize {
            1
        }
        fn hessian(&self) -> Vec<(usize, usize, f64)> {
            vec![(0, 0, 2.0)]
        }
        fn cost(&mut self, x: &[f64]) -> f64 {
            x[0] * x[0]
        }
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
            g[0] = 2.0 * x[0];
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-10.0], vec![10.0])
        }
        fn constraints(&mut self, x: &[f64], _jac: bool, out: &mut Constraints) {
            out.clear();
            out.eq.push(
                x[0] * x[0] + 1.0,
                Tag { family: 3, node: 7 },
                [(0, 2.0 * x[0])],
            );
        }
    }

    #[test]
    fn infeasible_problem_is_reported_with_its_row() {
        let out = solve(&mut Impossible, &[0.5], &Settings::default(), |_| {});
        assert_eq!(out.status, Status::Infeasible);
        let worst = out
            .violations
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert_eq!(worst.0, Tag { family: 3, node: 7 });
        assert!((worst.1 - 1.0).abs() < 1e-6);
    }
}
