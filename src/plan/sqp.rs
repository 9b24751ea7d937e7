//! Trust-region SQP with an ℓ1 exact-penalty merit (in the style of
//! TrajOpt), Newton steps first and Clarabel for the QPs whose inequalities,
//! bounds or trust region bind.
//!
//! The problem: minimise a quadratic cost f(x) = ½xᵀHx + cᵀx + f₀ (H
//! constant, PSD) subject to nonlinear equalities h(x) = 0, inequalities
//! g(x) ≤ 0, second-order cones ‖v(x)‖ ≤ r, and bounds lo ≤ x ≤ hi (kept
//! hard: they are linear). Merit: φ(x) = f(x) + μ(Σ|h| + Σ max(0, g) +
//! Σ max(0, ‖v‖ − r)). Each iteration linearises the constraints and, near
//! feasibility, solves the equality-only QP (one Newton step on the KKT
//! system, banded LDLᵀ): inside the trust region and keeping the linearised
//! inequalities, cones and bounds it *is* the QP's solution; beyond the
//! trust region, or shortened to stay inside the bounds, it is tried too. A
//! rejected Newton step gets a second-order correction from the same
//! factorisation and a backtracking line search. Otherwise the trust-region
//! QP (equalities exact, then with slacks so it is always feasible) is
//! solved by Clarabel. A step is accepted when the true merit improvement
//! is at least `improve_ratio` of the model's; the trust region grows or
//! shrinks; when the merit stops improving with constraints still violated
//! the penalty μ grows. The model Hessian carries the problem's Lagrangian
//! curvature ([`Problem::curvature`]), so the iteration converges
//! quadratically; a KKT test after a Newton step ends it without a
//! confirming QP.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::banded::{self, Envelope};
use super::nullspace::{Fallback, NullSpace};

/// Sparse rows (constraint values with their gradients), each named by a
/// tag of the problem's own type `T` ([`Problem::Tag`]): the SQP only
/// carries the names back in its [`Outcome`].
#[derive(Debug, Clone)]
pub struct Rows<T> {
    pub value: Vec<f64>,
    pub tag: Vec<T>,
    start: Vec<usize>,
    pub col: Vec<usize>,
    pub val: Vec<f64>,
}

impl<T> Default for Rows<T> {
    fn default() -> Self {
        Self {
            value: Vec::new(),
            tag: Vec::new(),
            start: Vec::new(),
            col: Vec::new(),
            val: Vec::new(),
        }
    }
}

impl<T> Rows<T> {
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
    pub fn push(&mut self, value: f64, tag: T, entries: impl IntoIterator<Item = (usize, f64)>) {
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
pub struct Cone<T> {
    pub radius: f64,
    pub tag: T,
    /// Rows of v (value and gradient).
    pub rows: Rows<T>,
}

/// Constraint values (and gradients) at a point.
#[derive(Debug, Clone)]
pub struct Constraints<T> {
    /// h(x) = 0.
    pub eq: Rows<T>,
    /// g(x) ≤ 0.
    pub ineq: Rows<T>,
    /// ‖v(x)‖ ≤ r.
    pub cones: Vec<Cone<T>>,
}

impl<T> Default for Constraints<T> {
    fn default() -> Self {
        Self {
            eq: Rows::default(),
            ineq: Rows::default(),
            cones: Vec::new(),
        }
    }
}

impl<T> Constraints<T> {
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
}

impl<T: Copy> Constraints<T> {
    /// Violation of every row by tag (equalities |h|, inequalities max(0,g),
    /// cones max(0, ‖v‖ − r)).
    pub fn violations(&self) -> Vec<(T, f64)> {
        let mut out: Vec<(T, f64)> = Vec::new();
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

fn cone_violation<T>(c: &Cone<T>) -> f64 {
    let n = c.rows.value.iter().map(|v| v * v).sum::<f64>().sqrt();
    (n - c.radius).max(0.0)
}

/// A nonlinear program with a quadratic cost.
pub trait Problem {
    /// The name of a constraint row (for reports).
    type Tag: Copy;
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
    fn constraints(&mut self, x: &[f64], jacobian: bool, out: &mut Constraints<Self::Tag>);
    /// Upper triangle (row ≤ col) of the constraint curvature Σ λᵢ∇²cᵢ(x)
    /// (or an approximation of it) for the multipliers `m`, one per row of
    /// `con` (the constraints at x, as the SQP just evaluated them), such
    /// that H + this is positive semidefinite: the model's Hessian. Default:
    /// none (Gauss-Newton-like SQP, linear convergence on optimality).
    fn curvature(
        &mut self,
        _x: &[f64],
        _con: &Constraints<Self::Tag>,
        _m: &Multipliers,
    ) -> Vec<(usize, usize, f64)> {
        Vec::new()
    }

    /// What the last [`Problem::curvature`] call left out of the exact
    /// Σ λᵢ∇²cᵢ to keep H + its curvature positive semidefinite, as
    /// upper-triangle triplets to add to it (default: nothing left out).
    /// Taken: a second call before the next `curvature` returns nothing.
    /// The equality-only Newton step takes the exact curvature when its
    /// reduced Hessian Zᵀ(H + exact)Z is positive definite (the null-space
    /// method's test), which is all a Newton step needs; the trust-region
    /// QPs keep the convex model.
    fn curvature_left_out(&mut self) -> Vec<(usize, usize, f64)> {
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
    fn zeros<T>(con: &Constraints<T>) -> Self {
        Self {
            eq: vec![0.0; con.eq.len()],
            ineq: vec![0.0; con.ineq.len()],
            cone: con.cones.iter().map(|c| vec![0.0; c.rows.len()]).collect(),
        }
    }

    /// Fit these multipliers (the last step's, one per row of the
    /// linearisation it was found at) to the rows of `con` (the next
    /// linearisation's): false (no curvature) when they cannot be matched.
    /// The equality rows must be as many. An inequality family or the cones
    /// whose rows are not as many (collision rows that came within their
    /// activation distance or left it) get zero multipliers when theirs
    /// were all zero (always after a Newton step: it keeps the equalities
    /// only), which are exactly the multipliers of the new rows; nonzero
    /// ones can no longer be matched to their rows. A trust-region QP's
    /// interior-point duals are small but never exactly zero, so after a
    /// QP step a change in the row counts still drops the curvature. (With
    /// equal counts the rows are matched by position: a collision row's tag
    /// does not name its pair.) Until round 6 any change in the row counts
    /// dropped the whole curvature for that linearisation, a Gauss–Newton
    /// step: exp1's collocation step 2e-5 → 1e-6, not quadratic.
    fn fit<T>(&mut self, con: &Constraints<T>) -> bool {
        let zero = |m: &[f64]| m.iter().all(|l| *l == 0.0);
        if self.eq.len() != con.eq.len() {
            return false;
        }
        if self.ineq.len() != con.ineq.len() {
            if !zero(&self.ineq) {
                return false;
            }
            self.ineq.clear();
            self.ineq.resize(con.ineq.len(), 0.0);
        }
        let same_cones = self.cone.len() == con.cones.len()
            && self
                .cone
                .iter()
                .zip(&con.cones)
                .all(|(m, c)| m.len() == c.rows.len());
        if !same_cones {
            if !self.cone.iter().all(|m| zero(m)) {
                return false;
            }
            self.cone = con.cones.iter().map(|c| vec![0.0; c.rows.len()]).collect();
        }
        true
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
    /// 1e-5 relative, as the improvements shrink quadratically), or when a
    /// rejected step's model promised less than it.
    pub min_approx_improve_frac: f64,
    /// Converged when the step's largest component is below this (1e-9).
    pub min_step: f64,
    /// Maximum QP solves in total (200).
    pub max_iterations: usize,
    /// Below this largest violation a step is first tried with the
    /// equalities imposed exactly (0.1).
    pub near_feasible: f64,
    /// A second-order correction imposes the shifted equalities exactly
    /// when their largest violation is below this (1e-3).
    pub soc_hard_eq: f64,
    /// Largest trust radius (1e3).
    pub max_trust_radius: f64,
    /// Try the equality-only Newton step even when it leaves the trust
    /// region (still inside the bounds, inequalities and cones): accepted
    /// by the usual ratio test it replaces the trust-region QP and the
    /// radius grows to cover it (true).
    pub newton_beyond_trust: bool,
    /// Converged without a further QP when, after a Newton step, every row
    /// is within `constraint_tol` and the Lagrangian gradient is within
    /// this times max(1, ‖∇f‖∞) (1e-9).
    pub optimality_tol: f64,
    /// Step fractions a rejected Newton step is tried at before the
    /// trust-region QP ([0.5, 0.25, 0.125]; empty: none).
    pub line_search: Vec<f64>,
    /// A Newton step leaving the bounds or a linearised inequality is
    /// shortened to stay inside them, when that keeps at least this
    /// fraction of it (0.25); otherwise the trust-region QP is solved.
    pub min_newton_fraction: f64,
    /// Clarabel's absolute and relative duality-gap tolerances (1e-11).
    pub qp_tol_gap: f64,
    /// Clarabel's feasibility tolerance (1e-11).
    pub qp_tol_feas: f64,
    /// Clarabel's κ/τ tolerance (1e-9).
    pub qp_tol_ktratio: f64,
    /// Clarabel's iteration limit per QP (100).
    pub qp_max_iter: u32,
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
            near_feasible: 0.1,
            soc_hard_eq: 1e-3,
            max_trust_radius: 1e3,
            newton_beyond_trust: true,
            optimality_tol: 1e-9,
            line_search: vec![0.5, 0.25, 0.125],
            min_newton_fraction: 0.25,
            qp_tol_gap: 1e-11,
            qp_tol_feas: 1e-11,
            qp_tol_ktratio: 1e-9,
            qp_max_iter: 100,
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
        pos("near_feasible", self.near_feasible)?;
        pos("optimality_tol", self.optimality_tol)?;
        if !(self.min_newton_fraction > 0.0 && self.min_newton_fraction <= 1.0) {
            return Err(format!(
                "solver.min_newton_fraction must be in (0, 1], got {}",
                self.min_newton_fraction
            ));
        }
        pos("soc_hard_eq", self.soc_hard_eq)?;
        pos("qp_tol_gap", self.qp_tol_gap)?;
        pos("qp_tol_feas", self.qp_tol_feas)?;
        pos("qp_tol_ktratio", self.qp_tol_ktratio)?;
        if !(self.max_trust_radius.is_finite() && self.max_trust_radius >= self.trust_radius) {
            return Err(format!(
                "solver.max_trust_radius must be finite and >= trust_radius ({}), got {}",
                self.trust_radius, self.max_trust_radius
            ));
        }
        if let Some(a) = self.line_search.iter().find(|a| !(**a > 0.0 && **a < 1.0)) {
            return Err(format!(
                "solver.line_search: every fraction must be in (0, 1), got {a}"
            ));
        }
        if self.qp_max_iter == 0 {
            return Err("solver.qp_max_iter must be >= 1".into());
        }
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
    /// The trust region shrank below `min_trust_radius` without an
    /// acceptable step, at the largest penalty, constraints violated.
    TrustRegionCollapsed,
    /// Clarabel failed on every QP until the trust region collapsed, at the
    /// largest penalty: its status.
    QpFailed(QpFailure),
}

/// Clarabel's status when a QP was not solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpFailure {
    PrimalInfeasible,
    DualInfeasible,
    MaxIterations,
    MaxTime,
    NumericalError,
    InsufficientProgress,
    /// Setup failed or another status.
    Other,
}

impl From<SolverStatus> for QpFailure {
    fn from(s: SolverStatus) -> Self {
        match s {
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                QpFailure::PrimalInfeasible
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                QpFailure::DualInfeasible
            }
            SolverStatus::MaxIterations => QpFailure::MaxIterations,
            SolverStatus::MaxTime => QpFailure::MaxTime,
            SolverStatus::NumericalError => QpFailure::NumericalError,
            SolverStatus::InsufficientProgress => QpFailure::InsufficientProgress,
            _ => QpFailure::Other,
        }
    }
}

impl Status {
    /// What the status says, for reports.
    pub fn describe(self) -> String {
        match self {
            Status::Converged => "converged".into(),
            Status::Infeasible => "infeasible".into(),
            Status::IterationLimit => "hit the iteration limit".into(),
            Status::TrustRegionCollapsed => "stopped: the trust region collapsed".into(),
            Status::QpFailed(f) => format!("stopped: the QP solver failed ({f:?})"),
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.describe())
    }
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
    /// How the step was found.
    pub step: StepKind,
}

/// How an iteration's step was found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepKind {
    /// The equality-only Newton step (one KKT solve), at this fraction of
    /// its length (1 unless the line search cut it).
    Newton(f64),
    /// Clarabel's trust-region QP.
    Qp,
}

/// Result of a solve.
#[derive(Debug, Clone)]
pub struct Outcome<T> {
    pub status: Status,
    pub x: Vec<f64>,
    pub cost: f64,
    /// Largest single-row violation at x.
    pub max_violation: f64,
    /// Every row's violation at x.
    pub violations: Vec<(T, f64)>,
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

fn clarabel_settings(s: &Settings) -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false,
        tol_gap_abs: s.qp_tol_gap,
        tol_gap_rel: s.qp_tol_gap,
        tol_feas: s.qp_tol_feas,
        tol_ktratio: s.qp_tol_ktratio,
        max_iter: s.qp_max_iter,
        ..DefaultSettings::default()
    }
}

/// The merit-model QP's layout, shared by its builder and the reader of its
/// duals. Variables z = [p (n), t_eq (slack equalities only), t_in, t_cone].
/// Rows of A, in order:
///
/// | block | rows | cone |
/// |---|---|---|
/// | equalities, exact (`hard_eq`) | −h − Jp = 0, one per row | zero |
/// | equalities with slacks | −h − Jp + t ≥ 0 and h + Jp + t ≥ 0 | nonnegative |
/// | inequalities | −g − Gp + t ≥ 0 and t ≥ 0 | nonnegative |
/// | cone slacks | t ≥ 0 | nonnegative |
/// | bounds and trust region | hi − p ≥ 0 and p − lo ≥ 0, per variable | nonnegative |
/// | cones | [r + t; v + Jp] | second-order, one per cone |
struct QpLayout {
    hard_eq: bool,
    n_eq: usize,
    n_ineq: usize,
    cone_rows: Vec<usize>,
}

impl QpLayout {
    fn new<T>(con: &Constraints<T>, hard_eq: bool) -> Self {
        Self {
            hard_eq,
            n_eq: con.eq.len(),
            n_ineq: con.ineq.len(),
            cone_rows: con.cones.iter().map(|c| c.rows.len()).collect(),
        }
    }
    /// Slack columns of the equalities (0 when exact).
    fn eq_slacks(&self) -> usize {
        if self.hard_eq { 0 } else { self.n_eq }
    }
    fn eq_slack_col(&self, n: usize, i: usize) -> usize {
        n + i
    }
    fn ineq_slack_col(&self, n: usize, i: usize) -> usize {
        n + self.eq_slacks() + i
    }
    fn cone_slack_col(&self, n: usize, k: usize) -> usize {
        n + self.eq_slacks() + self.n_ineq + k
    }
    fn columns(&self, n: usize) -> usize {
        self.cone_slack_col(n, self.cone_rows.len())
    }
    /// First row of the equality block and rows per equality.
    fn eq_rows(&self) -> usize {
        if self.hard_eq { 1 } else { 2 }
    }
    fn ineq_row(&self, i: usize) -> usize {
        self.n_eq * self.eq_rows() + 2 * i
    }
    fn cone_slack_row(&self, k: usize) -> usize {
        self.ineq_row(self.n_ineq) + k
    }
    fn bound_row(&self, j: usize) -> usize {
        self.cone_slack_row(self.cone_rows.len()) + 2 * j
    }
    fn cone_row(&self, n: usize, k: usize) -> usize {
        self.bound_row(n) + self.cone_rows[..k].iter().map(|r| 1 + r).sum::<usize>()
    }

    /// The constraint multipliers from Clarabel's duals z.
    fn multipliers<T>(&self, con: &Constraints<T>, n: usize, z: &[f64]) -> Multipliers {
        let mut m = Multipliers::zeros(con);
        for i in 0..self.n_eq {
            let r = i * self.eq_rows();
            m.eq[i] = if self.hard_eq { z[r] } else { z[r] - z[r + 1] };
        }
        for i in 0..self.n_ineq {
            m.ineq[i] = z[self.ineq_row(i)];
        }
        for (k, rows) in self.cone_rows.iter().enumerate() {
            let r = self.cone_row(n, k) + 1;
            for i in 0..*rows {
                m.cone[k][i] = -z[r + i];
            }
        }
        m
    }
}

/// The QP's A as triplets.
#[derive(Default)]
struct Triplets {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, r: usize, c: usize, v: f64) {
        self.i.push(r);
        self.j.push(c);
        self.v.push(v);
    }
    /// Row r: sign·(gradient of `rows[i]`).
    fn push_row<T: Copy>(&mut self, r: usize, rows: &Rows<T>, i: usize, sign: f64) {
        for (c, v) in rows.entries(i) {
            self.push(r, c, sign * v);
        }
    }
}

/// The QP's P (nz × nz) from the model Hessian's upper-triangle triplets.
fn cost_matrix(hess: &[(usize, usize, f64)], nz: usize) -> CscMatrix<f64> {
    let (mut pi, mut pj, mut pv) = (
        Vec::with_capacity(hess.len()),
        Vec::with_capacity(hess.len()),
        Vec::with_capacity(hess.len()),
    );
    for &(r, c, v) in hess {
        pi.push(r);
        pj.push(c);
        pv.push(v);
    }
    CscMatrix::new_from_triplets(nz, nz, pi, pj, pv)
}

/// Build the merit-model QP in `layout` (see [`QpLayout`]).
fn build_qp<T: Copy>(
    layout: &QpLayout,
    hess: &[(usize, usize, f64)],
    grad: &[f64],
    con: &Constraints<T>,
    lo: &[f64],
    hi: &[f64],
    penalty: f64,
) -> Qp {
    let n = grad.len();
    let nz = layout.columns(n);
    let p = cost_matrix(hess, nz);
    let mut q = Vec::with_capacity(nz);
    q.extend_from_slice(grad);
    q.resize(nz, penalty);
    let mut a = Triplets::default();
    let mut b = Vec::new();
    let mut cones = Vec::new();
    for i in 0..con.eq.len() {
        let h = con.eq.value[i];
        if layout.hard_eq {
            a.push_row(b.len(), &con.eq, i, 1.0);
            b.push(-h);
        } else {
            let t = layout.eq_slack_col(n, i);
            a.push_row(b.len(), &con.eq, i, 1.0);
            a.push(b.len(), t, -1.0);
            b.push(-h);
            a.push_row(b.len(), &con.eq, i, -1.0);
            a.push(b.len(), t, -1.0);
            b.push(h);
        }
    }
    if layout.hard_eq && !con.eq.is_empty() {
        cones.push(SupportedConeT::ZeroConeT(con.eq.len()));
    }
    // With slacks the equality rows open the nonnegative block.
    let nonneg_start = if layout.hard_eq { b.len() } else { 0 };
    debug_assert_eq!(b.len(), layout.ineq_row(0));
    for i in 0..con.ineq.len() {
        let t = layout.ineq_slack_col(n, i);
        a.push_row(b.len(), &con.ineq, i, 1.0);
        a.push(b.len(), t, -1.0);
        b.push(-con.ineq.value[i]);
        a.push(b.len(), t, -1.0);
        b.push(0.0);
    }
    debug_assert_eq!(b.len(), layout.cone_slack_row(0));
    for k in 0..con.cones.len() {
        a.push(b.len(), layout.cone_slack_col(n, k), -1.0);
        b.push(0.0);
    }
    debug_assert_eq!(b.len(), layout.bound_row(0));
    for j in 0..n {
        a.push(b.len(), j, 1.0);
        b.push(hi[j]);
        a.push(b.len(), j, -1.0);
        b.push(-lo[j]);
    }
    cones.push(SupportedConeT::NonnegativeConeT(b.len() - nonneg_start));
    for (k, cone) in con.cones.iter().enumerate() {
        debug_assert_eq!(b.len(), layout.cone_row(n, k));
        a.push(b.len(), layout.cone_slack_col(n, k), -1.0);
        b.push(cone.radius);
        for i in 0..cone.rows.len() {
            a.push_row(b.len(), &cone.rows, i, -1.0);
            b.push(cone.rows.value[i]);
        }
        cones.push(SupportedConeT::SecondOrderConeT(1 + cone.rows.len()));
    }
    let rows = b.len();
    Qp {
        p,
        q,
        a: CscMatrix::new_from_triplets(rows, nz, a.i, a.j, a.v),
        b,
        cones,
        n,
    }
}

/// Solve the QP; returns the step p (first n entries) and the duals z, or
/// Clarabel's status when it did not solve it.
fn solve_qp(qp: &Qp, settings: &Settings) -> Result<(Vec<f64>, Vec<f64>), SolverStatus> {
    let mut solver = DefaultSolver::new(
        &qp.p,
        &qp.q,
        &qp.a,
        &qp.b,
        &qp.cones,
        clarabel_settings(settings),
    )
    .map_err(|_| SolverStatus::Unsolved)?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok((
            solver.solution.x[..qp.n].to_vec(),
            std::mem::take(&mut solver.solution.z),
        )),
        other => Err(other),
    }
}

/// The linearisation at x with its values replaced by c(x + p) − J p (the
/// second-order-correction model), family by family: a family whose rows
/// at x + p are not the same rows (collision rows that came within their
/// activation distance, a cone of another size) keeps its linearisation.
fn shift_linearisation<T: Copy>(
    con: &Constraints<T>,
    trial: &Constraints<T>,
    p: &[f64],
) -> Constraints<T> {
    let shift = |out: &mut Rows<T>, at: &Rows<T>| {
        if at.len() == out.len() {
            for i in 0..out.len() {
                let jp: f64 = out.entries(i).map(|(c, v)| v * p[c]).sum();
                out.value[i] = at.value[i] - jp;
            }
        }
    };
    let mut out = con.clone();
    shift(&mut out.eq, &trial.eq);
    shift(&mut out.ineq, &trial.ineq);
    if trial.cones.len() == con.cones.len() {
        for (c, t) in out.cones.iter_mut().zip(&trial.cones) {
            shift(&mut c.rows, &t.rows);
        }
    }
    out
}

/// The QP with the linearised equalities only (no bounds, inequalities or
/// cones): min ½pᵀHp + gᵀp s.t. h + Jp = 0, i.e. one Newton step, solved
/// directly from its KKT system [H Jᵀ; J 0][p; λ] = [−g; −h]. When every
/// equality row touches one block of consecutive variables (the
/// collocation's rows: one node each) by the null-space method of
/// [`nullspace`](super::nullspace), exactly and block by block; otherwise
/// (or when that method refuses the blocks, see
/// [`Fallback`](super::nullspace::Fallback)) by an LDLᵀ in the banded
/// elimination order (with a small static regularisation removed again by
/// iterative refinement): the envelope factorisation of
/// [`banded`](super::banded), or Clarabel's sparse QDLDL when the envelope
/// would be much larger than the matrix (an order that is not banded). The
/// factorisation is kept: the second-order correction solves the same
/// matrix with another right-hand side.
struct Kkt {
    path: KktPath,
    /// Why the null-space path was not taken (when it was tried).
    fallback: Option<Fallback>,
    null: NullSpace,
    envelope: Envelope,
    sparse: Option<Box<clarabel::qdldl::QDLDLFactorisation<f64>>>,
    /// Upper-triangle triplets of K without the regularisation (the LDLᵀ
    /// paths).
    ki: Vec<usize>,
    kj: Vec<usize>,
    kv: Vec<f64>,
    n: usize,
    m: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum KktPath {
    NullSpace,
    Envelope,
    Sparse,
}

/// Static regularisation of the KKT system's lower-right block.
const KKT_DELTA: f64 = 1e-9;

/// Second-order corrections of one Newton step at most (IPOPT's
/// `max_soc`).
const MAX_CORRECTIONS: usize = 4;

/// A further correction is made only when the last one reduced the largest
/// violation by at least this factor (IPOPT's `kappa_soc`).
const CORRECTION_DECREASE: f64 = 0.99;

/// An accepted full Newton step is corrected as well (and the better point
/// taken) when its trial point keeps more than this fraction of the largest
/// violation: the linearisation's error, quadratic in the step, is then as
/// large as the violation it removed (exp1's collocation legs: 1.5e-2 →
/// 1.1e-2 after the first step of 0.12 rad; corrected, 1.6e-3). Only from a
/// point violating the constraints by more than `constraint_tol`: at a
/// feasible point "more than half" of a round-off violation means nothing,
/// and near a solution a Newton step reduces the violation quadratically.
const CORRECT_ACCEPTED: f64 = 0.5;

/// The violation a feasible point's last Newton step is taken to remove
/// however short it is (see `State::try_candidate`).
const FINAL_VIOLATION: f64 = 1e-12;

/// A null-space solve is kept when its residual is at most this fraction of
/// the right-hand side (else the LDLᵀ path, with its refinement, solves
/// the system): a hundred times the largest measured.
const NULL_SPACE_RESIDUAL: f64 = 1e-11;

/// The envelope factorisation is used while its envelope holds at most this
/// many entries per entry of K's upper triangle (the peer problem's banded
/// systems: ~3; a dense matrix: ~1).
const ENVELOPE_PER_ENTRY: usize = 16;

impl Kkt {
    /// Factor K for the Hessian `hess` and the equalities of `con`.
    fn new<T>(hess: &[(usize, usize, f64)], n: usize, con: &Constraints<T>) -> Option<Self> {
        Self::factor(hess, n, con, None)
    }

    /// [`Kkt::new`], reusing `previous`'s storage (the SQP keeps the last
    /// linearisation's system): no reallocation when the size repeats.
    fn factor<T>(
        hess: &[(usize, usize, f64)],
        n: usize,
        con: &Constraints<T>,
        previous: Option<Kkt>,
    ) -> Option<Self> {
        Self::factor_with(hess, n, con, previous, true)
    }

    /// [`Kkt::factor`] by the null-space method alone: the system (in
    /// `previous`'s storage) and whether it is factored (false when the
    /// method refuses it, an indefinite reduced Hessian among its reasons).
    fn factor_null_space<T>(
        hess: &[(usize, usize, f64)],
        n: usize,
        con: &Constraints<T>,
        previous: Option<Kkt>,
    ) -> (Self, bool) {
        let mut kkt = Self::storage(n, con, previous);
        let factored = kkt.null.factor(hess, n, &con.eq).is_ok();
        kkt.path = KktPath::NullSpace;
        (kkt, factored)
    }

    /// `previous`'s storage (or new) for a system of `n` variables and the
    /// equalities of `con`.
    fn storage<T>(n: usize, con: &Constraints<T>, previous: Option<Kkt>) -> Self {
        let mut kkt = previous.unwrap_or_else(|| Kkt {
            path: KktPath::NullSpace,
            fallback: None,
            null: NullSpace::default(),
            envelope: Envelope::default(),
            sparse: None,
            ki: Vec::new(),
            kj: Vec::new(),
            kv: Vec::new(),
            n,
            m: 0,
        });
        kkt.n = n;
        kkt.m = con.eq.len();
        kkt.fallback = None;
        kkt.sparse = None;
        kkt
    }

    /// [`Kkt::factor`], trying the null-space method first when
    /// `null_space`.
    fn factor_with<T>(
        hess: &[(usize, usize, f64)],
        n: usize,
        con: &Constraints<T>,
        previous: Option<Kkt>,
        null_space: bool,
    ) -> Option<Self> {
        let mut kkt = Self::storage(n, con, previous);
        if null_space {
            match kkt.null.factor(hess, n, &con.eq) {
                Ok(()) => {
                    kkt.path = KktPath::NullSpace;
                    return Some(kkt);
                }
                Err(why) => kkt.fallback = Some(why),
            }
        }
        kkt.factor_ldl(hess, con)?;
        Some(kkt)
    }

    /// The LDLᵀ of the regularised K in the banded order (envelope, or
    /// QDLDL when the envelope is too wide); None on a non-finite pivot.
    fn factor_ldl<T>(&mut self, hess: &[(usize, usize, f64)], con: &Constraints<T>) -> Option<()> {
        let n = self.n;
        kkt_triplets(hess, n, con, &mut self.ki, &mut self.kj, &mut self.kv);
        let dim = n + con.eq.len();
        let perm = banded_order(n, con);
        let (ki, kj, kv) = (&self.ki, &self.kj, &self.kv);
        let entries = ki.iter().zip(kj).zip(kv).map(|((&r, &c), &v)| (r, c, v));
        match self
            .envelope
            .factor(&perm, |i| i < n, entries, ENVELOPE_PER_ENTRY * ki.len())
        {
            Ok(()) => self.path = KktPath::Envelope,
            Err(banded::Failure::Wide) => {
                use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettings};
                let k = csc_from_triplets(dim, ki, kj, kv);
                let settings = QDLDLSettings {
                    Dsigns: Some((0..dim).map(|i| if i < n { 1 } else { -1 }).collect()),
                    perm: Some(perm),
                    ..QDLDLSettings::default()
                };
                self.sparse = Some(Box::new(QDLDLFactorisation::new(&k, Some(settings)).ok()?));
                self.path = KktPath::Sparse;
            }
            Err(banded::Failure::Pivot | banded::Failure::NotDefinite) => return None,
        }
        // The refinement residual uses K without the regularisation.
        for ((r, c), v) in self.ki.iter().zip(&self.kj).zip(self.kv.iter_mut()) {
            if r == c && *r >= n {
                *v = 0.0;
            }
        }
        Some(())
    }

    /// x ← K̃⁻¹ x with the factored (regularised) K̃ (the LDLᵀ paths).
    fn ldl_solve(&mut self, x: &mut [f64]) {
        match self.path {
            KktPath::Envelope => self.envelope.solve(x),
            KktPath::Sparse => self.sparse.as_mut().expect("factored").solve(x),
            KktPath::NullSpace => unreachable!("no LDLᵀ on the null-space path"),
        }
    }

    /// K x into `out`, from the upper triangle (the LDLᵀ paths).
    fn apply(&self, x: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for ((&r, &c), &v) in self.ki.iter().zip(&self.kj).zip(&self.kv) {
            out[r] += v * x[c];
            if r != c {
                out[c] += v * x[r];
            }
        }
    }

    /// The step and multipliers (p, λ) for cost gradient `grad` and
    /// equality values `h`, or None when the refined residual stays large.
    fn solve(&mut self, grad: &[f64], h: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
        let mut rhs: Vec<f64> = grad.iter().map(|g| -g).collect();
        rhs.extend(h.iter().map(|h| -h));
        let scale = rhs.iter().fold(1.0f64, |a, b| a.max(b.abs()));
        let (mut x, err) = match self.path {
            KktPath::NullSpace => self.solve_null_space(&rhs, scale),
            KktPath::Envelope | KktPath::Sparse => self.refine_ldl(&rhs, scale),
        };
        if !x.iter().all(|v| v.is_finite()) || err > 1e-9 * scale {
            return None;
        }
        let lambda = x.split_off(self.n);
        Some((x, lambda))
    }

    /// [`Kkt::solve`]; when the null-space solve misses the residual test,
    /// K is factored again by the LDLᵀ (from the same `hess` and `con` as
    /// the factorisation) and solved by it.
    fn solve_or_refactor<T>(
        &mut self,
        hess: &[(usize, usize, f64)],
        con: &Constraints<T>,
        grad: &[f64],
        h: &[f64],
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        let solved = self.solve(grad, h);
        if solved.is_some() || self.path != KktPath::NullSpace {
            return solved;
        }
        self.factor_ldl(hess, con)?;
        self.solve(grad, h)
    }

    /// The null-space solve of K x = rhs and its residual's largest entry
    /// (which the solve returns). No iterative refinement: the solve is
    /// exact, and its residual is at the round-off of evaluating K's
    /// residual itself (on the peer problem and the bundled tasks at most
    /// 2.2e-13 of the right-hand side; a refinement round did not lower
    /// it). A residual above [`NULL_SPACE_RESIDUAL`] sends the system to
    /// the LDLᵀ path ([`Kkt::solve_or_refactor`]).
    fn solve_null_space(&mut self, rhs: &[f64], scale: f64) -> (Vec<f64>, f64) {
        let (n, dim) = (self.n, rhs.len());
        let mut x = vec![0.0; dim];
        let mut r = vec![0.0; dim];
        let (top, bottom) = rhs.split_at(n);
        let (p, l) = x.split_at_mut(n);
        let err = self.null.solve(top, bottom, p, l, &mut r);
        if err.is_nan() || err > NULL_SPACE_RESIDUAL * scale {
            return (x, f64::INFINITY);
        }
        (x, err)
    }

    /// The LDLᵀ solve of the regularised K̃ with iterative refinement
    /// against K without the regularisation: up to five rounds, until the
    /// residual is at round-off (1e-13 of the right-hand side) or stops
    /// shrinking (halving at least), keeping the better point; each round's
    /// residual is the next round's right-hand side and the convergence
    /// test, one K product per round.
    fn refine_ldl(&mut self, rhs: &[f64], scale: f64) -> (Vec<f64>, f64) {
        let dim = rhs.len();
        let mut x = rhs.to_vec();
        self.ldl_solve(&mut x);
        let mut kx = vec![0.0; dim];
        let mut r = vec![0.0; dim];
        let mut trial = vec![0.0; dim];
        let mut residual = |kkt: &Self, x: &[f64], r: &mut [f64]| {
            kkt.apply(x, &mut kx);
            let mut err = 0.0f64;
            for ((ri, a), b) in r.iter_mut().zip(rhs).zip(&kx) {
                *ri = a - b;
                err = err.max(ri.abs());
            }
            err
        };
        let mut err = residual(self, &x, &mut r);
        for _ in 0..5 {
            if err.is_nan() || err <= 1e-13 * scale {
                break;
            }
            self.ldl_solve(&mut r);
            for ((t, xi), ri) in trial.iter_mut().zip(&x).zip(&r) {
                *t = xi + ri;
            }
            let next = residual(self, &trial, &mut r);
            let shrank = next <= 0.5 * err;
            if next < err {
                std::mem::swap(&mut x, &mut trial);
                err = next;
            }
            if !shrank {
                break;
            }
        }
        (x, err)
    }
}

/// One Newton step on the equalities (see [`Kkt`]): (p, λ), or None.
fn solve_equality_qp<T>(
    hess: &[(usize, usize, f64)],
    grad: &[f64],
    con: &Constraints<T>,
) -> Option<(Vec<f64>, Vec<f64>)> {
    Kkt::new(hess, grad.len(), con)?.solve_or_refactor(hess, con, grad, &con.eq.value)
}

/// Upper-triangle triplets of the regularised K into (ki, kj, kv): H (+0 on
/// its diagonal so every diagonal entry exists), Jᵀ above the −δI block.
fn kkt_triplets<T>(
    hess: &[(usize, usize, f64)],
    n: usize,
    con: &Constraints<T>,
    ki: &mut Vec<usize>,
    kj: &mut Vec<usize>,
    kv: &mut Vec<f64>,
) {
    let m = con.eq.len();
    let cap = hess.len() + n + 2 * m + con.eq.col.len();
    for v in [&mut *ki, &mut *kj] {
        v.clear();
        v.reserve(cap);
    }
    kv.clear();
    kv.reserve(cap);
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
        kv.push(-KKT_DELTA);
    }
}

/// Banded elimination order of K instead of AMD: each row right after the
/// last variable it touches. The collocation's rows touch one node each and
/// its Hessian couples nodes k..k+2, so K in this order is block-banded and
/// the factorisation costs O(N) (AMD's ordering costs more than the
/// factorisation itself on these systems).
fn banded_order<T>(n: usize, con: &Constraints<T>) -> Vec<usize> {
    let m = con.eq.len();
    let mut keyed: Vec<(usize, usize)> = (0..m)
        .map(|i| (con.eq.entries(i).map(|e| e.0).max().unwrap_or(0), i))
        .collect();
    keyed.sort_unstable();
    let mut perm = Vec::with_capacity(n + m);
    let mut r = 0;
    for j in 0..n {
        perm.push(j);
        while r < m && keyed[r].0 == j {
            perm.push(n + keyed[r].1);
            r += 1;
        }
    }
    perm
}

/// A square CSC matrix from triplets (duplicates summed), by a counting sort
/// on the columns: O(nnz + dim), where a comparison sort of the triplets
/// would cost O(nnz log nnz).
fn csc_from_triplets(dim: usize, ri: &[usize], cj: &[usize], v: &[f64]) -> CscMatrix<f64> {
    let mut colptr = vec![0usize; dim + 1];
    for &c in cj {
        colptr[c + 1] += 1;
    }
    for c in 0..dim {
        colptr[c + 1] += colptr[c];
    }
    let mut next = colptr.clone();
    let mut entries = vec![(0usize, 0.0f64); ri.len()];
    for ((&r, &c), &x) in ri.iter().zip(cj).zip(v) {
        entries[next[c]] = (r, x);
        next[c] += 1;
    }
    let mut out_ptr = Vec::with_capacity(dim + 1);
    let mut rowval = Vec::with_capacity(ri.len());
    let mut nzval = Vec::with_capacity(ri.len());
    out_ptr.push(0);
    for c in 0..dim {
        let col = &mut entries[colptr[c]..colptr[c + 1]];
        col.sort_unstable_by_key(|e| e.0);
        for &(r, x) in col.iter() {
            if rowval.len() > *out_ptr.last().expect("non-empty") && rowval.last() == Some(&r) {
                *nzval.last_mut().expect("non-empty") += x;
            } else {
                rowval.push(r);
                nzval.push(x);
            }
        }
        out_ptr.push(rowval.len());
    }
    CscMatrix::new(dim, dim, out_ptr, rowval, nzval)
}

/// Whether step p keeps the linearised inequalities and cones satisfied and
/// stays inside the bounds (then the equality-only QP solved the full QP).
fn step_respects_inequalities<T: Copy>(
    con: &Constraints<T>,
    p: &[f64],
    lo: &[f64],
    hi: &[f64],
) -> bool {
    let lin = |rows: &Rows<T>, i: usize| {
        rows.value[i] + rows.entries(i).map(|(c, v)| v * p[c]).sum::<f64>()
    };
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
fn model_violation<T: Copy>(con: &Constraints<T>, p: &[f64]) -> f64 {
    let lin = |rows: &Rows<T>, i: usize| {
        rows.value[i] + rows.entries(i).map(|(c, v)| v * p[c]).sum::<f64>()
    };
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

/// The SQP's state between iterations.
struct State<T> {
    x: Vec<f64>,
    penalty: f64,
    radius: f64,
    iterations: usize,
    multipliers: Option<Multipliers>,
    /// Constraints (with gradients) at x, cost gradient and model Hessian.
    con: Constraints<T>,
    grad: Vec<f64>,
    hess: Vec<(usize, usize, f64)>,
    cost_hess: Vec<(usize, usize, f64)>,
    lo_x: Vec<f64>,
    hi_x: Vec<f64>,
    /// The last accepted step was an equality-only Newton step.
    last_newton: bool,
    /// The last linearisation's Newton KKT factorisation, whose storage
    /// the next one reuses.
    reuse: Option<Kkt>,
}

/// One linearisation: the point's cost and merit and the equality-only
/// Newton step (near feasibility).
struct Linearisation {
    /// The first-order optimality conditions hold at x (see
    /// [`State::kkt_satisfied`]): no QP needed.
    optimal: bool,
    cost: f64,
    merit: f64,
    near_feasible: bool,
    newton: Option<(Vec<f64>, Vec<f64>)>,
    /// Its factored KKT matrix (for the second-order correction).
    kkt: Option<Kkt>,
    /// The Newton step's Hessian when it is not the model's (the exact
    /// curvature, [`Problem::curvature_left_out`]).
    newton_hess: Option<Vec<(usize, usize, f64)>>,
}

impl Linearisation {
    /// The Hessian of the Newton step's model: its own, or the model's.
    fn newton_hess<'a>(&'a self, model: &'a [(usize, usize, f64)]) -> &'a [(usize, usize, f64)] {
        self.newton_hess.as_deref().unwrap_or(model)
    }
}

/// How the search at one linearisation ended.
enum Search {
    /// A step was accepted; `improved`: worth another linearisation.
    Accepted { improved: bool },
    /// The model promises nothing more (a stationary point of the merit).
    Stationary,
    /// The trust region shrank below `min_trust_radius`; the last QP's
    /// failure, if every QP failed.
    Collapsed(Option<SolverStatus>),
    /// `max_iterations` reached.
    Limit,
}

/// A step to try at the current linearisation.
struct Candidate {
    p: Vec<f64>,
    /// The multipliers it comes with.
    m: Multipliers,
    /// Within the trust region.
    inside: bool,
    /// The equality-only Newton step (else the trust-region QP's).
    newton: bool,
}

/// A candidate step as the ratio test sees it.
struct Step<'a> {
    p: &'a [f64],
    /// Model merit improvement the step promises.
    model_improve: f64,
    /// Its largest component.
    step_max: f64,
    newton: bool,
}

/// A trial point.
struct Trial<T> {
    x: Vec<f64>,
    con: Constraints<T>,
    cost: f64,
    merit: f64,
}

fn evaluate<T: Copy>(problem: &mut dyn Problem<Tag = T>, x: Vec<f64>, penalty: f64) -> Trial<T> {
    let mut con = Constraints::default();
    problem.constraints(&x, false, &mut con);
    let cost = problem.cost(&x);
    Trial {
        merit: cost + penalty * con.l1_violation(),
        x,
        con,
        cost,
    }
}

fn plus(x: &[f64], p: &[f64], alpha: f64) -> Vec<f64> {
    x.iter().zip(p).map(|(a, b)| a + alpha * b).collect()
}

impl<T: Copy> State<T> {
    /// Model merit of step p at the current linearisation.
    fn model_merit(&self, hess: &[(usize, usize, f64)], cost: f64, p: &[f64]) -> f64 {
        let gp: f64 = self.grad.iter().zip(p).map(|(a, b)| a * b).sum();
        cost + gp + quad(hess, p) + self.penalty * model_violation(&self.con, p)
    }

    /// Trust-region step bounds (the variable bounds intersected with the box).
    fn step_bounds(&self, radius: f64) -> (Vec<f64>, Vec<f64>) {
        let n = self.x.len();
        let lo = (0..n)
            .map(|j| (self.lo_x[j] - self.x[j]).max(-radius))
            .collect();
        let hi = (0..n)
            .map(|j| (self.hi_x[j] - self.x[j]).min(radius))
            .collect();
        (lo, hi)
    }

    /// Whether x is a KKT point to tolerance: every row within
    /// `constraint_tol` and, with the last accepted step's multipliers
    /// (a Newton step's: only equalities active, no bound at its limit),
    /// the Lagrangian gradient ‖∇f + Jᵀλ‖∞ ≤ `optimality_tol`·max(1, ‖∇f‖∞).
    /// After a Newton step that residual is second order in the step, so
    /// this ends the solve without the confirming QP whose model
    /// improvement would be below `min_model_improve`.
    fn kkt_satisfied(&self, settings: &Settings) -> bool {
        let Some(m) = &self.multipliers else {
            return false;
        };
        if !self.last_newton
            || m.eq.len() != self.con.eq.len()
            || !self.con.ineq.is_empty()
                && self
                    .con
                    .ineq
                    .value
                    .iter()
                    .any(|g| *g > -settings.constraint_tol)
            || self.con.max_violation() > settings.constraint_tol
        {
            return false;
        }
        let inside =
            (0..self.x.len()).all(|j| self.x[j] > self.lo_x[j] && self.x[j] < self.hi_x[j]);
        let cones_inside = self
            .con
            .cones
            .iter()
            .all(|c| c.rows.value.iter().map(|v| v * v).sum::<f64>().sqrt() < c.radius);
        if !inside || !cones_inside {
            return false;
        }
        let mut r = self.grad.clone();
        for (i, l) in m.eq.iter().enumerate() {
            for (c, v) in self.con.eq.entries(i) {
                r[c] += l * v;
            }
        }
        let scale = self.grad.iter().fold(1.0f64, |a, g| a.max(g.abs()));
        r.iter().all(|v| v.abs() <= settings.optimality_tol * scale)
    }

    /// Linearise at x: constraints, gradient, multiplier estimate on the
    /// first call, the model Hessian, and the Newton step near feasibility.
    fn linearise(
        &mut self,
        problem: &mut dyn Problem<Tag = T>,
        settings: &Settings,
    ) -> Linearisation {
        problem.constraints(&self.x, true, &mut self.con);
        problem.gradient(&self.x, &mut self.grad);
        if self.multipliers.is_none() && !self.con.eq.is_empty() {
            // First linearisation: estimate the equality multipliers from
            // the KKT system with the cost Hessian alone, so the first QP
            // already carries the constraints' curvature.
            self.multipliers =
                solve_equality_qp(&self.cost_hess, &self.grad, &self.con).map(|(_, z)| {
                    let mut m = Multipliers::zeros(&self.con);
                    m.eq.copy_from_slice(&z);
                    m
                });
        }
        let cost = problem.cost(&self.x);
        let merit = cost + self.penalty * self.con.l1_violation();
        let near_feasible = self.con.max_violation() < settings.near_feasible;
        if self.kkt_satisfied(settings) {
            // Converged: no curvature and no KKT system needed.
            return Linearisation {
                optimal: true,
                cost,
                merit,
                near_feasible,
                newton: None,
                kkt: None,
                newton_hess: None,
            };
        }
        self.hess.clear();
        self.hess.extend_from_slice(&self.cost_hess);
        let mut left_out = Vec::new();
        if let Some(m) = &mut self.multipliers
            && m.fit(&self.con)
        {
            self.hess.extend(problem.curvature(&self.x, &self.con, m));
            left_out = problem.curvature_left_out();
        }
        // The Newton step does not depend on the trust radius: one KKT
        // solve per linearisation; with the exact curvature when the model's
        // left some out and the null-space method finds the reduced Hessian
        // positive definite.
        let (mut kkt, mut newton, mut newton_hess) = (None, None, None);
        if near_feasible && !left_out.is_empty() {
            let mut exact = self.hess.clone();
            exact.extend(left_out);
            let (mut k, factored) =
                Kkt::factor_null_space(&exact, self.x.len(), &self.con, self.reuse.take());
            if factored {
                newton = k.solve(&self.grad, &self.con.eq.value);
            }
            if newton.is_some() {
                (kkt, newton_hess) = (Some(k), Some(exact));
            } else {
                self.reuse = Some(k);
            }
        }
        if near_feasible && newton.is_none() {
            kkt = Kkt::factor(&self.hess, self.x.len(), &self.con, self.reuse.take());
            newton = kkt.as_mut().and_then(|k| {
                k.solve_or_refactor(&self.hess, &self.con, &self.grad, &self.con.eq.value)
            });
        }
        Linearisation {
            newton,
            kkt,
            newton_hess,
            optimal: false,
            cost,
            merit,
            near_feasible,
        }
    }

    /// The trust-region QP (equalities exact, then with slacks), solved
    /// by Clarabel: the step and its multipliers, or Clarabel's status.
    fn trust_region_qp(
        &self,
        con: &Constraints<T>,
        hard_first: bool,
        radius: f64,
        settings: &Settings,
    ) -> Result<(Vec<f64>, Multipliers), SolverStatus> {
        let (lo, hi) = self.step_bounds(radius);
        let n = self.x.len();
        let mut last = SolverStatus::Unsolved;
        for hard in [true, false] {
            if hard && !hard_first {
                continue;
            }
            let layout = QpLayout::new(con, hard);
            match solve_qp(
                &build_qp(&layout, &self.hess, &self.grad, con, &lo, &hi, self.penalty),
                settings,
            ) {
                Ok((p, z)) => return Ok((p, layout.multipliers(con, n, &z))),
                Err(status) => last = status,
            }
        }
        Err(last)
    }

    /// Try step p (from the linearisation `lin`) at fractions `alphas` of
    /// its length: the first whose true merit improvement is at least
    /// `improve_ratio` of the model's. Returns it with its fraction.
    fn line_search(
        &self,
        problem: &mut dyn Problem<Tag = T>,
        lin: &Linearisation,
        p: &[f64],
        alphas: &[f64],
        settings: &Settings,
    ) -> Option<(Trial<T>, f64)> {
        for &alpha in alphas {
            let pa: Vec<f64> = p.iter().map(|v| alpha * v).collect();
            let model_improve =
                lin.merit - self.model_merit(lin.newton_hess(&self.hess), lin.cost, &pa);
            if model_improve <= 0.0 {
                return None;
            }
            let t = evaluate(problem, plus(&self.x, p, alpha), self.penalty);
            if (lin.merit - t.merit) / model_improve > settings.improve_ratio {
                return Some((t, alpha));
            }
        }
        None
    }

    /// Second-order correction of a rejected step p (against the Maratos
    /// effect): keep the Jacobian, shift the linearisation to the trial
    /// point's constraint values, c(x + p) − J p, and re-solve.
    fn second_order_correction(
        &self,
        problem: &mut dyn Problem<Tag = T>,
        lin: &Linearisation,
        trial: &Constraints<T>,
        p: &[f64],
        model_improve: f64,
        settings: &Settings,
    ) -> Option<Trial<T>> {
        let shifted = shift_linearisation(&self.con, trial, p);
        let hard = shifted.max_violation() < settings.soc_hard_eq;
        let (pc, _) = self
            .trust_region_qp(&shifted, hard, self.radius, settings)
            .ok()?;
        let t = evaluate(problem, plus(&self.x, &pc, 1.0), self.penalty);
        ((lin.merit - t.merit) / model_improve > settings.improve_ratio).then_some(t)
    }

    /// The second-order correction of a Newton step, as a Newton step
    /// itself: the same KKT matrix with the equalities shifted to
    /// h(x + p) − J p; tried when it stays inside the bounds and keeps the
    /// linearised inequalities and cones. Repeated from each corrected point
    /// (shifted to h(x + p_c) − J p_c: a chord iteration towards the
    /// constraints with the same factorisation), up to [`MAX_CORRECTIONS`]
    /// times while each reduces the largest violation by the factor
    /// [`CORRECTION_DECREASE`] (IPOPT's `max_soc` and `kappa_soc`); the
    /// first corrected point the ratio test accepts.
    fn newton_correction(
        &self,
        problem: &mut dyn Problem<Tag = T>,
        lin: &mut Linearisation,
        trial: &Constraints<T>,
        p: &[f64],
        model_improve: f64,
        settings: &Settings,
    ) -> Option<Trial<T>> {
        let (lo, hi) = self.step_bounds(f64::INFINITY);
        let mut last: Option<(Trial<T>, Vec<f64>)> = None;
        for _ in 0..MAX_CORRECTIONS {
            let (at, step) = match &last {
                Some((t, pc)) => (&t.con, pc.as_slice()),
                None => (trial, p),
            };
            let before = at.max_violation();
            let shifted = shift_linearisation(&self.con, at, step);
            // The exact curvature's system was factored by the null-space
            // method only (it may be indefinite, which the LDLᵀ fallback
            // does not handle): solved as `linearise` solved it, no refactor.
            let kkt = lin.kkt.as_mut()?;
            let (pc, _) = if lin.newton_hess.is_some() {
                kkt.solve(&self.grad, &shifted.eq.value)?
            } else {
                kkt.solve_or_refactor(&self.hess, &self.con, &self.grad, &shifted.eq.value)?
            };
            if !step_respects_inequalities(&shifted, &pc, &lo, &hi) {
                return None;
            }
            let t = evaluate(problem, plus(&self.x, &pc, 1.0), self.penalty);
            if (lin.merit - t.merit) / model_improve > settings.improve_ratio {
                return Some(t);
            }
            // A trial with NaN rows ends the corrections (`max_violation`
            // would skip its NaNs; the merit keeps them).
            if !t.merit.is_finite() {
                return None;
            }
            let decreased = t.con.max_violation() < CORRECTION_DECREASE * before;
            if !decreased {
                return None;
            }
            last = Some((t, pc));
        }
        None
    }

    /// Shorten a Newton step that leaves the bounds or a linearised
    /// inequality to the largest fraction α ≥ `min_newton_fraction` that
    /// keeps them (and the cones, halving α up to four times): true when
    /// found, p then scaled by α.
    fn truncate(&self, p: &mut [f64], lo: &[f64], hi: &[f64], settings: &Settings) -> bool {
        let mut alpha = 1.0f64;
        for j in 0..p.len() {
            if p[j] > hi[j] {
                alpha = alpha.min(hi[j] / p[j]);
            } else if p[j] < lo[j] {
                alpha = alpha.min(lo[j] / p[j]);
            }
        }
        for i in 0..self.con.ineq.len() {
            let g = self.con.ineq.value[i];
            let gp: f64 = self.con.ineq.entries(i).map(|(c, v)| v * p[c]).sum();
            if g <= 0.0 && g + gp > 0.0 {
                alpha = alpha.min(-g / gp);
            }
        }
        // Stay strictly inside: 99.5 % of the way to the first boundary.
        alpha *= 0.995;
        for _ in 0..5 {
            if alpha < settings.min_newton_fraction {
                return false;
            }
            let pa: Vec<f64> = p.iter().map(|v| alpha * v).collect();
            if step_respects_inequalities(&self.con, &pa, lo, hi) {
                p.copy_from_slice(&pa);
                return true;
            }
            alpha *= 0.5;
        }
        false
    }

    /// Search for an accepted step at the current linearisation: the Newton
    /// step (inside the trust region, or beyond it with a backtracking line
    /// search), then trust-region QPs with a shrinking radius.
    fn search(
        &mut self,
        problem: &mut dyn Problem<Tag = T>,
        lin: &mut Linearisation,
        settings: &Settings,
        progress: &mut dyn FnMut(&IterationInfo),
    ) -> Search {
        let mut newton_ok = lin.newton.is_some();
        loop {
            if self.iterations >= settings.max_iterations {
                return Search::Limit;
            }
            self.iterations += 1;
            let mut newton_step = None;
            if newton_ok && let Some((p, z)) = &lin.newton {
                newton_step = self.newton_candidate(p, z, settings);
                newton_ok = newton_step.is_some();
            }
            let candidate = match newton_step {
                Some(c) => c,
                None => {
                    match self.trust_region_qp(&self.con, lin.near_feasible, self.radius, settings)
                    {
                        Ok((p, m)) => Candidate {
                            p,
                            m,
                            inside: true,
                            newton: false,
                        },
                        Err(status) => {
                            self.radius *= settings.shrink;
                            if self.radius < settings.min_trust_radius {
                                return Search::Collapsed(Some(status));
                            }
                            continue;
                        }
                    }
                }
            };
            let (from_newton, inside) = (candidate.newton, candidate.inside);
            if let Some(end) = self.try_candidate(problem, lin, candidate, settings, progress) {
                return end;
            }
            if from_newton {
                newton_ok = false;
                if !inside {
                    // The trust-region QP at the current radius next.
                    continue;
                }
            }
            self.radius *= settings.shrink;
            if self.radius < settings.min_trust_radius {
                return Search::Collapsed(None);
            }
        }
    }

    /// The Newton step `p` (equality multipliers `z`) as a candidate: the
    /// equality-only QP's solution is the QP's whenever it leaves every
    /// inequality, cone and bound inactive (the common case near the end);
    /// beyond the trust region (but inside the bounds, or shortened to stay
    /// inside them) it is tried with a line search.
    fn newton_candidate(&self, p: &[f64], z: &[f64], settings: &Settings) -> Option<Candidate> {
        let (lo, hi) = self.step_bounds(self.radius);
        let inside = step_respects_inequalities(&self.con, p, &lo, &hi);
        let (blo, bhi) = self.step_bounds(f64::INFINITY);
        let mut p = p.to_vec();
        let usable = inside
            || settings.newton_beyond_trust
                && (step_respects_inequalities(&self.con, &p, &blo, &bhi)
                    || self.truncate(&mut p, &blo, &bhi, settings));
        usable.then(|| {
            let mut m = Multipliers::zeros(&self.con);
            m.eq.copy_from_slice(&z[..self.con.eq.len()]);
            Candidate {
                p,
                m,
                inside,
                newton: true,
            }
        })
    }

    /// Try a candidate step: `Some` ends the search (stationary, or the
    /// step, corrected or cut, accepted), `None` rejects it.
    fn try_candidate(
        &mut self,
        problem: &mut dyn Problem<Tag = T>,
        lin: &mut Linearisation,
        c: Candidate,
        settings: &Settings,
        progress: &mut dyn FnMut(&IterationInfo),
    ) -> Option<Search> {
        let hess = if c.newton {
            lin.newton_hess(&self.hess)
        } else {
            &self.hess
        };
        let model_improve = lin.merit - self.model_merit(hess, lin.cost, &c.p);
        let step_max = c.p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let from_newton = c.newton;
        let info = |merit, cost, violation, radius, accepted, alpha| IterationInfo {
            iteration: self.iterations,
            merit,
            cost,
            violation,
            trust_radius: radius,
            penalty: self.penalty,
            accepted,
            step: if from_newton {
                StepKind::Newton(alpha)
            } else {
                StepKind::Qp
            },
        };
        let violation = self.con.max_violation();
        if self.negligible_step(model_improve, step_max, from_newton, settings) {
            progress(&info(
                lin.merit,
                lin.cost,
                violation,
                self.radius,
                false,
                1.0,
            ));
            return Some(Search::Stationary);
        }
        let step = Step {
            p: &c.p,
            model_improve,
            step_max,
            newton: from_newton,
        };
        let radius = self.radius;
        // An improvement below `min_approx_improve_frac` of the merit.
        let settled = settings.min_approx_improve_frac * lin.merit.abs().max(1e-12);
        let negligible = |gain: f64| gain <= settled;
        let Some((t, alpha)) = self.accepted_trial(problem, lin, &step, settings) else {
            progress(&info(lin.merit, lin.cost, violation, radius, false, 1.0));
            // A feasible point where even the model promises less than
            // `min_approx_improve_frac` of the merit, and the truth did not
            // deliver it: converged to round-off (the test an accepted
            // step gets). Smaller trust regions would only be rejected in
            // turn, each a Clarabel QP.
            if violation <= settings.constraint_tol && negligible(model_improve) {
                return Some(Search::Stationary);
            }
            return None;
        };
        let size = alpha * step_max;
        progress(&info(
            t.merit,
            t.cost,
            t.con.max_violation(),
            radius,
            true,
            alpha,
        ));
        let improved =
            !negligible(lin.merit - t.merit) || t.con.max_violation() > settings.constraint_tol;
        self.take(t.x, size, c, settings);
        Some(Search::Accepted { improved })
    }

    /// Whether a candidate is too small to try: its model improvement
    /// below `min_model_improve`, or its step below `min_step`. A Newton
    /// step below `min_step` that would still remove a violation above
    /// [`FINAL_VIOLATION`] is tried (one evaluation, no QP): stopping there
    /// leaves up to `constraint_tol` that this step removes (the peer
    /// problem at N = 20 stopped at 2.9e-10 for want of a 1e-10 rad step).
    fn negligible_step(
        &self,
        model_improve: f64,
        step_max: f64,
        newton: bool,
        settings: &Settings,
    ) -> bool {
        let finishing = newton && self.con.max_violation() > FINAL_VIOLATION;
        model_improve < settings.min_model_improve || (step_max < settings.min_step && !finishing)
    }

    /// Move to an accepted point `x`, `size` from the last one (the step's
    /// largest component), with the candidate's multipliers; the trust
    /// region grows (and covers a step from beyond it).
    fn take(&mut self, x: Vec<f64>, size: f64, c: Candidate, settings: &Settings) {
        if !c.inside {
            self.radius = self.radius.max(size);
        }
        self.radius = (self.radius * settings.expand).min(settings.max_trust_radius);
        self.x = x;
        self.multipliers = Some(c.m);
        self.last_newton = c.newton;
    }

    /// The trial point a step leads to when the ratio test accepts it: the
    /// full step, else its second-order correction, else (a Newton step)
    /// the line search; with the fraction of the step taken. An accepted
    /// full Newton step from an infeasible point that kept more than
    /// [`CORRECT_ACCEPTED`] of the violation is replaced by its correction
    /// when that has the lower merit.
    fn accepted_trial(
        &self,
        problem: &mut dyn Problem<Tag = T>,
        lin: &mut Linearisation,
        step: &Step<'_>,
        settings: &Settings,
    ) -> Option<(Trial<T>, f64)> {
        let (p, model_improve) = (step.p, step.model_improve);
        let full = evaluate(problem, plus(&self.x, p, 1.0), self.penalty);
        let fraction = |t: &Trial<T>| {
            let size = plus(&t.x, &self.x, -1.0)
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()));
            size / step.step_max.max(f64::MIN_POSITIVE)
        };
        if (lin.merit - full.merit) / model_improve > settings.improve_ratio {
            // Accepted, but the constraints' curvature kept much of the
            // violation: the corrected point too, the better of the two.
            if step.newton
                && self.con.max_violation() > settings.constraint_tol
                && full.con.max_violation() > CORRECT_ACCEPTED * self.con.max_violation()
                && let Some(t) =
                    self.newton_correction(problem, lin, &full.con, p, model_improve, settings)
                && t.merit < full.merit
            {
                let alpha = fraction(&t);
                return Some((t, alpha));
            }
            return Some((full, 1.0));
        }
        let soc = if step.newton {
            self.newton_correction(problem, lin, &full.con, p, model_improve, settings)
        } else {
            self.second_order_correction(problem, lin, &full.con, p, model_improve, settings)
        };
        match soc {
            Some(t) => {
                let alpha = fraction(&t);
                Some((t, alpha))
            }
            None if step.newton => {
                self.line_search(problem, lin, p, &settings.line_search, settings)
            }
            None => None,
        }
    }
}

/// Solve `problem` from `x0` (clamped into the bounds).
pub fn solve<T: Copy>(
    problem: &mut dyn Problem<Tag = T>,
    x0: &[f64],
    settings: &Settings,
    mut progress: impl FnMut(&IterationInfo),
) -> Outcome<T> {
    let n = problem.dim();
    let (lo_x, hi_x) = problem.bounds();
    let x: Vec<f64> = x0
        .iter()
        .zip(lo_x.iter().zip(&hi_x))
        .map(|(&v, (&l, &h))| v.clamp(l, h))
        .collect();
    let cost_hess = problem.hessian();
    let mut st = State {
        x,
        penalty: settings.penalty,
        radius: settings.trust_radius,
        iterations: 0,
        multipliers: None,
        con: Constraints::default(),
        grad: vec![0.0; n],
        hess: cost_hess.clone(),
        cost_hess,
        lo_x,
        hi_x,
        last_newton: false,
        reuse: None,
    };
    let status = if n == 0 {
        // Nothing to optimise: report the constraints as they are.
        problem.constraints(&st.x, false, &mut st.con);
        if st.con.max_violation() <= settings.constraint_tol {
            Status::Converged
        } else {
            Status::Infeasible
        }
    } else {
        run(problem, &mut st, settings, &mut progress)
    };
    problem.constraints(&st.x, false, &mut st.con);
    Outcome {
        status,
        max_violation: st.con.max_violation(),
        violations: st.con.violations(),
        cost: problem.cost(&st.x),
        x: st.x,
        iterations: st.iterations,
        penalty: st.penalty,
    }
}

/// The outer loops: minimise the merit at fixed penalty (linearise, search,
/// repeat), then raise the penalty while constraints stay violated.
fn run<T: Copy>(
    problem: &mut dyn Problem<Tag = T>,
    st: &mut State<T>,
    settings: &Settings,
    progress: &mut dyn FnMut(&IterationInfo),
) -> Status {
    loop {
        let ended = loop {
            let mut lin = st.linearise(problem, settings);
            if lin.optimal {
                break Search::Stationary;
            }
            let searched = st.search(problem, &mut lin, settings, progress);
            st.reuse = lin.kkt.take();
            match searched {
                Search::Accepted { improved: true } => {
                    // Keep the trust region from collapsing for the next
                    // linearisation.
                    st.radius = st.radius.max(settings.min_trust_radius * 10.0);
                }
                Search::Limit => return Status::IterationLimit,
                other => break other,
            }
        };
        let mut con = Constraints::default();
        problem.constraints(&st.x, false, &mut con);
        if con.max_violation() <= settings.constraint_tol {
            return Status::Converged;
        }
        if st.penalty * settings.penalty_increase > settings.max_penalty {
            return match ended {
                Search::Collapsed(Some(status)) => Status::QpFailed(QpFailure::from(status)),
                Search::Collapsed(None) => Status::TrustRegionCollapsed,
                _ => Status::Infeasible,
            };
        }
        st.penalty *= settings.penalty_increase;
        st.radius = settings.trust_radius;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_correction_shifts_the_equalities_when_an_inequality_appears() {
        // h(x) = x0² + x1 − 1 linearised at x = (1, 0): value 0, gradient
        // (2, 1). The trial x + p, p = (0.5, −1), has h = 0.25 and one
        // more inequality row (a collision pair inside its activation
        // distance). The equality's correction model is h(x + p) − J p =
        // 0.25 − (1 − 1) = 0.25 regardless; the inequality family, whose
        // rows differ, keeps the linearisation's (none).
        let mut con = Constraints::<&str>::default();
        con.eq.push(0.0, "h", [(0, 2.0), (1, 1.0)]);
        let mut trial = Constraints::<&str>::default();
        trial.eq.push(0.25, "h", [(0, 3.0), (1, 1.0)]);
        trial.ineq.push(-0.1, "g", [(0, 1.0)]);
        let shifted = shift_linearisation(&con, &trial, &[0.5, -1.0]);
        assert!(
            (shifted.eq.value[0] - 0.25).abs() < 1e-15,
            "{:?}",
            shifted.eq.value
        );
        assert_eq!(shifted.ineq.len(), 0);
        // The same rows at both points: every family is shifted.
        con.ineq.push(-0.5, "g", [(0, 1.0)]);
        let shifted = shift_linearisation(&con, &trial, &[0.5, -1.0]);
        assert!((shifted.ineq.value[0] - (-0.1 - 0.5)).abs() < 1e-15);
    }

    /// min (x-2)² + (y-1)² s.t. x² + y² = 1: the closest point of the unit
    /// circle to (2, 1) is (2, 1)/√5, cost (√5 − 1)².
    struct Circle;
    impl Problem for Circle {
        type Tag = &'static str;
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
        fn constraints(&mut self, x: &[f64], _jac: bool, out: &mut Constraints<&'static str>) {
            out.clear();
            let tag = "circle";
            out.eq.push(
                x[0] * x[0] + x[1] * x[1] - 1.0,
                tag,
                [(0, 2.0 * x[0]), (1, 2.0 * x[1])],
            );
        }
        fn curvature(
            &mut self,
            _x: &[f64],
            _con: &Constraints<&'static str>,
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

    /// [`Circle`] with an inequality row far from binding (x ≤ 9) that is
    /// only part of the problem once y < `below` (as a collision row within
    /// its activation distance): its multiplier is zero, so the solve must
    /// be the circle's step for step.
    struct AppearingRow {
        below: f64,
    }
    impl Problem for AppearingRow {
        type Tag = &'static str;
        fn dim(&self) -> usize {
            2
        }
        fn hessian(&self) -> Vec<(usize, usize, f64)> {
            Circle.hessian()
        }
        fn cost(&mut self, x: &[f64]) -> f64 {
            Circle.cost(x)
        }
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
            Circle.gradient(x, g)
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            Circle.bounds()
        }
        fn constraints(&mut self, x: &[f64], jac: bool, out: &mut Constraints<&'static str>) {
            Circle.constraints(x, jac, out);
            if x[1] < self.below {
                out.ineq.push(x[0] - 9.0, "far", [(0, 1.0)]);
            }
        }
        fn curvature(
            &mut self,
            x: &[f64],
            con: &Constraints<&'static str>,
            m: &Multipliers,
        ) -> Vec<(usize, usize, f64)> {
            Circle.curvature(x, con, m)
        }
    }

    #[test]
    fn a_row_that_appears_keeps_the_curvature() {
        // Until round 6 the iteration at which the row appeared had no
        // curvature at all (the multipliers did not match the rows): a
        // different, Gauss–Newton step there.
        let settings = Settings::default();
        let start = [0.85, 0.53];
        let plain = solve(&mut Circle, &start, &settings, |_| {});
        assert_eq!(plain.status, Status::Converged);
        // The row appears after the first step (y falls below 0.5 there).
        let mut appearing = AppearingRow { below: 0.5 };
        let out = solve(&mut appearing, &start, &settings, |_| {});
        assert_eq!(out.status, Status::Converged);
        assert_eq!(out.violations.len(), 2, "{:?}", out.violations);
        // The same steps, to the round-off of Clarabel's QPs with one
        // more (inactive) row.
        assert_eq!(out.iterations, plain.iterations);
        assert!(
            (out.x[0] - plain.x[0]).abs() < 1e-12 && (out.x[1] - plain.x[1]).abs() < 1e-12,
            "{:?} {:?}",
            out.x,
            plain.x
        );
    }

    #[test]
    fn multipliers_fit_changed_rows() {
        let mut con = Constraints::<&str>::default();
        con.eq.push(0.0, "h", [(0, 1.0)]);
        con.ineq.push(-1.0, "g", [(0, 1.0)]);
        let mut m = Multipliers {
            eq: vec![2.0],
            ineq: vec![],
            cone: vec![],
        };
        assert!(m.fit(&con));
        assert_eq!(
            (m.eq.as_slice(), m.ineq.as_slice()),
            (&[2.0][..], &[0.0][..])
        );
        // A nonzero inequality multiplier no longer names a row.
        m.ineq[0] = 1.0;
        con.ineq.push(-1.0, "g", [(0, 1.0)]);
        assert!(!m.fit(&con));
        con.eq.push(0.0, "h", [(0, 1.0)]);
        m.ineq = vec![0.0; 2];
        assert!(!m.fit(&con));
    }

    /// min x² + y² s.t. x + y ≥ 1 (g = 1 − x − y ≤ 0), y ≤ 0.2 by bound:
    /// optimum (0.8, 0.2), cost 0.68.
    struct HalfPlane;
    impl Problem for HalfPlane {
        type Tag = &'static str;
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
        fn constraints(&mut self, x: &[f64], _jac: bool, out: &mut Constraints<&'static str>) {
            out.clear();
            let tag = "half_plane";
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
        type Tag = &'static str;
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
        fn constraints(&mut self, x: &[f64], _jac: bool, out: &mut Constraints<&'static str>) {
            out.clear();
            let tag = "disk";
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
        type Tag = &'static str;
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
        fn constraints(&mut self, x: &[f64], _jac: bool, out: &mut Constraints<&'static str>) {
            out.clear();
            out.eq
                .push(x[0] * x[0] + 1.0, "impossible", [(0, 2.0 * x[0])]);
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
        assert_eq!(worst.0, "impossible");
        assert!((worst.1 - 1.0).abs() < 1e-6);
    }

    /// A pure Newton iteration on the peer problem at `nodes` nodes (the
    /// first system with the cost Hessian alone, then with the exact
    /// curvature at the last multipliers, until the step is below 1e-12,
    /// at most 8): `step` factors and solves each system, given the
    /// problem, x, its constraints and gradient, the model Hessian and the
    /// previous factorisation (for its storage), and returns the step, the
    /// multipliers and the factorisation. Returns the number of systems.
    fn peer_newton_walk(
        nodes: usize,
        mut step: impl FnMut(
            &mut crate::plan::collocation::Collocation,
            &[f64],
            &Constraints<crate::plan::collocation::Tag>,
            &[f64],
            &[(usize, usize, f64)],
            Option<Kkt>,
        ) -> (Vec<f64>, Vec<f64>, Kkt),
    ) -> usize {
        use crate::plan::collocation::{Collocation, Setup};
        use crate::robot::Robot;
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let robot = Robot::load(&root.join("tasks/bench/peer_nao.yaml")).unwrap();
        let mut p = Collocation::new(&robot, Setup::peer(&robot, nodes));
        let n = p.dim();
        let cost_hess = p.hessian();
        let mut x = p.interpolation();
        let mut multipliers: Option<Vec<f64>> = None;
        let mut previous = None;
        let mut systems = 0;
        for _ in 0..8 {
            let mut con = Constraints::default();
            p.constraints(&x, true, &mut con);
            let mut grad = vec![0.0; n];
            p.gradient(&x, &mut grad);
            let mut hess = cost_hess.clone();
            if let Some(z) = &multipliers {
                let mut m = Multipliers::zeros(&con);
                m.eq.copy_from_slice(z);
                hess.extend(p.curvature(&x, &con, &m));
            }
            let (dx, lambda, kkt) = step(&mut p, &x, &con, &grad, &hess, previous.take());
            systems += 1;
            x = plus(&x, &dx, 1.0);
            multipliers = Some(lambda);
            previous = Some(kkt);
            if dx.iter().fold(0.0f64, |a, v| a.max(v.abs())) < 1e-12 {
                break;
            }
        }
        systems
    }

    /// The peer problem's Newton KKT systems (the first multiplier
    /// estimate's, with the cost Hessian alone, and those with the exact
    /// curvature along the SQP's path, ending at the optimum): the envelope
    /// factorisation's solution against Clarabel's QDLDL on the same
    /// regularised matrix, same banded order, and both refined solutions'
    /// residuals on K itself.
    #[test]
    fn envelope_kkt_solves_match_qdldl_on_the_peer_problem() {
        use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettings};
        let systems = peer_newton_walk(12, |_, _, con, grad, hess, previous| {
            let n = grad.len();
            // The envelope factorisation, reusing the last one's storage.
            let mut kkt = Kkt::factor_with(hess, n, con, previous, false).expect("factored");
            assert_eq!(kkt.path, KktPath::Envelope);
            let (step, lambda) = kkt.solve(grad, &con.eq.value).expect("solved");
            // QDLDL on the same regularised matrix and order.
            let (mut ki, mut kj, mut kv) = (Vec::new(), Vec::new(), Vec::new());
            kkt_triplets(hess, n, con, &mut ki, &mut kj, &mut kv);
            let dim = n + con.eq.len();
            let k = csc_from_triplets(dim, &ki, &kj, &kv);
            let settings = QDLDLSettings {
                Dsigns: Some((0..dim).map(|i| if i < n { 1 } else { -1 }).collect()),
                perm: Some(banded_order(n, con)),
                ..QDLDLSettings::default()
            };
            let mut ldl = QDLDLFactorisation::new(&k, Some(settings)).unwrap();
            let mut rhs: Vec<f64> = grad.iter().map(|g| -g).collect();
            rhs.extend(con.eq.value.iter().map(|h| -h));
            let mut want = rhs.clone();
            ldl.solve(&mut want);
            let mut got = rhs.clone();
            kkt.ldl_solve(&mut got);
            let scale = want.iter().fold(1.0f64, |a, v| a.max(v.abs()));
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() <= 1e-9 * scale, "{g} vs {w}");
            }
            // The refined solution's residual on K (unregularised).
            let mut full = step.clone();
            full.extend_from_slice(&lambda);
            let mut kx = vec![0.0; dim];
            kkt.apply(&full, &mut kx);
            let rscale = rhs.iter().fold(1.0f64, |a, v| a.max(v.abs()));
            let err = rhs
                .iter()
                .zip(&kx)
                .fold(0.0f64, |a, (r, k)| a.max((r - k).abs()));
            assert!(err <= 1e-12 * rscale, "residual {err}");
            (step, lambda, kkt)
        });
        assert!(systems >= 4, "{systems} systems");
    }

    /// An arrow Hessian (variable 0 coupled to all others) has an envelope
    /// of the whole triangle: the KKT system falls back to QDLDL and still
    /// solves the Newton step.
    #[test]
    fn a_wide_envelope_falls_back_to_qdldl() {
        let n = 200;
        let mut hess: Vec<(usize, usize, f64)> = (0..n).map(|j| (j, j, 4.0)).collect();
        hess.extend((1..n).map(|j| (0, j, 0.01)));
        let mut con = Constraints::<&'static str>::default();
        con.eq.push(0.5, "sum", (0..n).map(|j| (j, 1.0)));
        let grad: Vec<f64> = (0..n).map(|j| (j as f64 * 0.1).sin()).collect();
        let mut kkt = Kkt::new(&hess, n, &con).unwrap();
        // One block of all 200 variables: too wide for the null space.
        assert_eq!(kkt.fallback, Some(Fallback::WideBlock));
        assert_eq!(kkt.path, KktPath::Sparse);
        let (p, lambda) = kkt.solve(&grad, &con.eq.value).unwrap();
        // Stationarity H p + g + Jᵀλ = 0 and the linearised row h + J p = 0.
        let mut hp = grad.clone();
        for &(r, c, v) in &hess {
            hp[r] += v * p[c];
            if r != c {
                hp[c] += v * p[r];
            }
        }
        assert!(hp.iter().all(|v| (v + lambda[0]).abs() < 1e-10));
        assert!((0.5 + p.iter().sum::<f64>()).abs() < 1e-10);
    }

    /// The peer problem's Newton systems along the SQP's path (as in
    /// `envelope_kkt_solves_match_qdldl_on_the_peer_problem`), each also
    /// with the second-order correction's right-hand side h(x + p) − J p:
    /// the null-space path (taken, storage reused) against the envelope
    /// path on the same system, 1e-9 of the largest entry.
    #[test]
    fn null_space_kkt_solves_match_the_envelope_path_on_the_peer_problem() {
        let close = |a: &[f64], b: &[f64]| {
            let scale = b.iter().fold(1.0f64, |s, v| s.max(v.abs()));
            a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9 * scale)
        };
        let systems = peer_newton_walk(16, |p, x, con, grad, hess, previous| {
            let n = grad.len();
            let mut kkt = Kkt::factor(hess, n, con, previous).expect("factored");
            assert_eq!((kkt.path, kkt.fallback), (KktPath::NullSpace, None));
            let mut ldl = Kkt::factor_with(hess, n, con, None, false).expect("factored");
            let (step, lambda) = kkt
                .solve_or_refactor(hess, con, grad, &con.eq.value)
                .expect("solved");
            let (want_step, want_lambda) = ldl.solve(grad, &con.eq.value).expect("solved");
            assert!(close(&step, &want_step) && close(&lambda, &want_lambda));
            // The second-order correction on the same factorisations.
            let mut trial = Constraints::default();
            p.constraints(&plus(x, &step, 1.0), false, &mut trial);
            let shifted = shift_linearisation(con, &trial, &step);
            let (pc, lc) = kkt
                .solve_or_refactor(hess, con, grad, &shifted.eq.value)
                .expect("solved");
            let (want_pc, want_lc) = ldl.solve(grad, &shifted.eq.value).expect("solved");
            assert!(close(&pc, &want_pc) && close(&lc, &want_lc));
            assert_eq!(kkt.path, KktPath::NullSpace);
            (step, lambda, kkt)
        });
        assert!(systems >= 4, "{systems} systems");
    }

    /// Two copies of one row (a consistent, rank-deficient block): the
    /// null-space path refuses it, the envelope LDLᵀ (regularised, refined)
    /// solves it: stationarity and the rows to 1e-9.
    #[test]
    fn a_rank_deficient_block_falls_back_to_the_envelope() {
        let n = 6;
        let hess: Vec<(usize, usize, f64)> = (0..n)
            .map(|j| (j, j, 2.0 + j as f64))
            .chain((0..n - 1).map(|j| (j, j + 1, 0.5)))
            .collect();
        let mut con = Constraints::<&'static str>::default();
        con.eq.push(0.3, "a", [(1, 1.0), (2, -2.0)]);
        con.eq.push(0.3, "a again", [(1, 1.0), (2, -2.0)]);
        con.eq.push(-0.1, "b", [(4, 1.0), (5, 1.0)]);
        let grad: Vec<f64> = (0..n).map(|j| (j as f64).cos()).collect();
        let mut kkt = Kkt::new(&hess, n, &con).unwrap();
        assert_eq!(kkt.fallback, Some(Fallback::RankDeficient));
        assert_eq!(kkt.path, KktPath::Envelope);
        let (p, lambda) = kkt
            .solve_or_refactor(&hess, &con, &grad, &con.eq.value)
            .unwrap();
        let mut r = grad.clone();
        for &(i, j, v) in &hess {
            r[i] += v * p[j];
            if i != j {
                r[j] += v * p[i];
            }
        }
        for (i, l) in lambda.iter().enumerate() {
            for (c, v) in con.eq.entries(i) {
                r[c] += l * v;
            }
        }
        assert!(r.iter().all(|v| v.abs() < 1e-9), "{r:?}");
        for i in 0..con.eq.len() {
            let jp: f64 = con.eq.entries(i).map(|(c, v)| v * p[c]).sum();
            assert!((con.eq.value[i] + jp).abs() < 1e-9);
        }
    }

    /// A null-space solve whose residual misses [`NULL_SPACE_RESIDUAL`]
    /// (forced here by scaling the stored null-space basis) is redone by the
    /// LDLᵀ path from the same matrix, which gives the exact step.
    #[test]
    fn a_null_space_solve_missing_its_residual_test_is_redone_by_the_ldlt() {
        let n = 4;
        let hess: Vec<(usize, usize, f64)> = (0..n).map(|j| (j, j, 2.0)).collect();
        let mut con = Constraints::<&'static str>::default();
        con.eq.push(0.5, "sum", (0..n).map(|j| (j, 1.0)));
        let grad = vec![1.0, 0.0, -1.0, 2.0];
        let mut kkt = Kkt::new(&hess, n, &con).unwrap();
        assert_eq!(kkt.path, KktPath::NullSpace);
        kkt.null.spoil_basis();
        // min Σ (x² + g x) s.t. Σx = −0.5: x_j = −(g_j + λ)/2, λ from the row.
        let (p, lambda) = kkt
            .solve_or_refactor(&hess, &con, &grad, &con.eq.value)
            .unwrap();
        assert_eq!(kkt.path, KktPath::Envelope);
        let l = (1.0 - grad.iter().sum::<f64>()) / n as f64;
        assert!((lambda[0] - l).abs() < 1e-12);
        for (pj, gj) in p.iter().zip(&grad) {
            assert!((pj + (gj + l) / 2.0).abs() < 1e-12);
        }
    }
}
