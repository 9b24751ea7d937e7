//! The collocation problem: constraint Jacobians against central
//! differences, and the peer study's benchmark problem solved to its
//! optimal cost.

use nalgebra::Vector3;
use padgrip::plan::collocation::{Collocation, Grasp, Mode, PEER_Q_INIT, Setup, Tag};
use padgrip::plan::sqp::{self, Constraints, Multipliers, Problem, Status};
use padgrip::robot::{Robot, Side};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn robot(path: &str) -> Robot {
    Robot::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
}

const Q_INIT: [f64; 10] = PEER_Q_INIT;

/// The peer problem's collocation with the grasp at Q_INIT as it is (no
/// override of its references), `mode`, the tilt cost and `collision`.
fn setup(r: &Robot, nodes: usize, mode: Mode, collision: Option<f64>) -> Setup {
    Setup {
        mode,
        grasp: Grasp::at(r, &Q_INIT),
        tilt_weight: 1.0,
        collision_margin: collision,
        collision_activation: 1.0,
        ..Setup::peer(r, nodes)
    }
}

#[test]
fn constraint_jacobians_equal_central_differences() {
    // Every row of every mode (and the collision rows) at random
    // configurations near the grasp: analytic gradient vs (c(q+h) − c(q−h))/2h,
    // h = 1e-6. Orientation rows go through log(R R₀ᵀ) with the exact inverse
    // left Jacobian, so they match to ~1e-8; collision rows through parry
    // pairs carry GJK's ~1e-4 witness precision (see robot_collision).
    let r = robot("robots/nao.yaml");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for mode in [Mode::Exact, Mode::Normal, Mode::Rigid] {
        let mut p = Collocation::new(&r, setup(&r, 3, mode, Some(0.01)));
        for _ in 0..10 {
            let q: Vec<f64> = Q_INIT
                .iter()
                .map(|v| v + rng.random_range(-0.2..0.2))
                .collect();
            let mut c = Constraints::default();
            p.node_rows(&q, 1, 0, true, &mut c);
            let h = 1e-6;
            let mut cp = Constraints::default();
            let mut cm = Constraints::default();
            for j in 0..10 {
                let mut qp = q.clone();
                qp[j] += h;
                let mut qm = q.clone();
                qm[j] -= h;
                cp.clear();
                cm.clear();
                p.node_rows(&qp, 1, 0, false, &mut cp);
                p.node_rows(&qm, 1, 0, false, &mut cm);
                assert_eq!(cp.eq.len(), c.eq.len());
                for i in 0..c.eq.len() {
                    let fd = (cp.eq.value[i] - cm.eq.value[i]) / (2.0 * h);
                    let an: f64 = c.eq.entries(i).filter(|e| e.0 == j).map(|e| e.1).sum();
                    assert!(
                        (fd - an).abs() < 1e-7,
                        "{mode:?} eq row {i} ({:?}) joint {j}: {an} vs {fd}",
                        c.eq.tag[i]
                    );
                }
                for (k, cone) in c.cones.iter().enumerate() {
                    for i in 0..cone.rows.len() {
                        let fd =
                            (cp.cones[k].rows.value[i] - cm.cones[k].rows.value[i]) / (2.0 * h);
                        let an: f64 = cone.rows.entries(i).filter(|e| e.0 == j).map(|e| e.1).sum();
                        assert!(
                            (fd - an).abs() < 1e-7,
                            "cone row {i} joint {j}: {an} vs {fd}"
                        );
                    }
                }
                if cp.ineq.len() == c.ineq.len() && cm.ineq.len() == c.ineq.len() {
                    for i in 0..c.ineq.len() {
                        let fd = (cp.ineq.value[i] - cm.ineq.value[i]) / (2.0 * h);
                        let an: f64 = c.ineq.entries(i).filter(|e| e.0 == j).map(|e| e.1).sum();
                        assert!(
                            (fd - an).abs() < 2e-3,
                            "collision row {i} joint {j}: {an} vs {fd}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn cost_gradient_and_hessian_are_consistent() {
    // The cost is quadratic: f(x + p) = f(x) + ∇f·p + ½pᵀHp exactly.
    let r = robot("robots/nao.yaml");
    let mut s = setup(&r, 6, Mode::Normal, None);
    s.rest_smoothing = true;
    let mut p = Collocation::new(&r, s);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let x: Vec<f64> = p
        .interpolation()
        .iter()
        .map(|v| v + rng.random_range(-0.1..0.1))
        .collect();
    let step: Vec<f64> = x.iter().map(|_| rng.random_range(-0.05..0.05)).collect();
    let mut g = vec![0.0; x.len()];
    p.gradient(&x, &mut g);
    let h = p.hessian();
    let mut quad = 0.0;
    for &(a, b, v) in &h {
        quad += if a == b {
            0.5 * v * step[a] * step[a]
        } else {
            v * step[a] * step[b]
        };
    }
    let xs: Vec<f64> = x.iter().zip(&step).map(|(a, b)| a + b).collect();
    let predicted = p.cost(&x) + g.iter().zip(&step).map(|(a, b)| a * b).sum::<f64>() + quad;
    assert!((p.cost(&xs) - predicted).abs() < 1e-10);
}

fn peer_problem(r: &Robot, nodes: usize) -> Setup {
    // The peer's rows: T_L − T_R = (0, 0.10, 0) and the normals' components
    // orthogonal to n_L = (0,−1,0), n_R = (0,1,0) held at zero.
    let mut s = setup(r, nodes, Mode::Normal, None);
    s.grasp.relative_translation = Vector3::new(0.0, 0.10, 0.0);
    s.grasp.normal_left = Vector3::new(0.0, -1.0, 0.0);
    s.grasp.normal_right = Vector3::new(0.0, 1.0, 0.0);
    s
}

#[test]
fn peer_benchmark_reaches_the_peer_optimum() {
    // CasADi + IPOPT (exact Hessian) optimum: 4.042324 at N = 10 and
    // 4.074239 at N = 20, node violation ≤ 2e-10. Required: same cost to
    // 1e-5 relative, violation ≤ 1e-8.
    let r = robot("tasks/bench/peer_nao.yaml");
    for (nodes, peer) in [(10, 4.042324), (20, 4.074239)] {
        let mut p = Collocation::new(&r, peer_problem(&r, nodes));
        let x0 = p.interpolation();
        let out = sqp::solve(&mut p, &x0, &sqp::Settings::default(), |_| {});
        assert_eq!(out.status, Status::Converged, "N = {nodes}");
        assert!(
            out.max_violation <= 1e-8,
            "N = {nodes}: violation {}",
            out.max_violation
        );
        let rel = (out.cost - peer).abs() / peer;
        assert!(
            rel < 1e-5,
            "N = {nodes}: cost {} vs peer {peer} (rel {rel:.1e})",
            out.cost
        );
    }
}

#[test]
fn jacobian_derivatives_equal_central_differences() {
    // ∂J/∂q_k in closed form (revolute chains: a_min × v_max and a_k × a_j)
    // against (J(q + h e_k) − J(q − h e_k)) / 2h, h = 1e-6, for both pads at
    // random configurations. Central differences are exact to O(h²) ≈ 1e-12
    // plus round-off ≈ 1e-16 / h = 1e-10: tolerance 1e-8.
    let r = robot("robots/nao.yaml");
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let h = 1e-6;
    let jac = |q: &[f64], side: Side| {
        let mut ws = r.workspace();
        r.fk(q, &mut ws).unwrap();
        let mut j = r.jacobian_buffer();
        r.pad_jacobian(&ws, side, &mut j);
        (ws, j)
    };
    for _ in 0..10 {
        let q: Vec<f64> = Q_INIT
            .iter()
            .map(|v| v + rng.random_range(-0.3..0.3))
            .collect();
        for side in [Side::Left, Side::Right] {
            let (ws, j) = jac(&q, side);
            let p = r.pad_pose(&ws, side).translation.vector;
            let mut dj = vec![r.jacobian_buffer(); 10];
            r.kin
                .jacobian_derivatives(&r.tree, &ws.frames, r.arm(side).pad_link, &p, &j, &mut dj);
            for k in 0..10 {
                let mut qp = q.clone();
                qp[k] += h;
                let mut qm = q.clone();
                qm[k] -= h;
                let fd = (jac(&qp, side).1 - jac(&qm, side).1) / (2.0 * h);
                let err = (&fd - &dj[k]).abs().max();
                assert!(err < 1e-8, "{side:?} q_{k}: |∂J − fd| = {err:.2e}");
            }
        }
    }
}

#[test]
fn lagrangian_hessians_equal_central_differences() {
    // The exact node Hessian ∇²(Σλᵢcᵢ + w‖φ‖²) of every mode (and of the
    // inverse-kinematics rows: pad targets and box centre) against central
    // differences of the analytic weighted gradient Σλᵢ∇cᵢ + 2wΣφᵢ∇φᵢ,
    // h = 1e-5, random configurations and multipliers of order 1. The
    // difference quotient is exact to O(h²) ≈ 1e-10 and its round-off is
    // ≈ 1e-16 / h = 1e-11; tolerance 1e-7 (entries are O(0.1–1)).
    let r = robot("robots/nao.yaml");
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    let h = 1e-5;
    let cases: Vec<(Mode, bool)> = vec![
        (Mode::Exact, false),
        (Mode::Normal, false),
        (Mode::Rigid, false),
        (Mode::Rigid, true),
        (Mode::Grasp, true),
    ];
    for (mode, targets) in cases {
        let mut s = setup(&r, 3, mode, None);
        if targets {
            s.box_centre = Some((Vector3::new(0.15, 0.0, 0.02), 0.7));
            if mode == Mode::Grasp {
                s.pad_targets = Some([
                    Vector3::new(0.15, 0.05, 0.0),
                    Vector3::new(0.15, -0.05, 0.0),
                ]);
            }
        }
        let w = if mode == Mode::Rigid { 0.8 } else { 0.0 };
        let mut p = Collocation::new(&r, s);
        for _ in 0..5 {
            let q: Vec<f64> = Q_INIT
                .iter()
                .map(|v| v + rng.random_range(-0.3..0.3))
                .collect();
            let mut c = Constraints::default();
            p.node_rows(&q, 1, 0, true, &mut c);
            let eq: Vec<f64> = (0..c.eq.len())
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let cone: Vec<f64> = c
                .cones
                .first()
                .map(|k| {
                    (0..k.rows.len())
                        .map(|_| rng.random_range(-1.0..1.0))
                        .collect()
                })
                .unwrap_or_default();
            let weighted = |p: &mut Collocation, q: &[f64]| -> Vec<f64> {
                let mut c = Constraints::default();
                p.node_rows(q, 1, 0, true, &mut c);
                let mut g = vec![0.0; 10];
                for (i, l) in eq.iter().enumerate() {
                    for (col, v) in c.eq.entries(i) {
                        g[col] += l * v;
                    }
                }
                if let Some(k) = c.cones.first() {
                    for (i, lc) in cone.iter().enumerate() {
                        let l = lc + 2.0 * w * k.rows.value[i];
                        for (col, v) in k.rows.entries(i) {
                            g[col] += l * v;
                        }
                    }
                }
                g
            };
            let hess = p.node_lagrangian_hessian(&q, &eq, &cone, w);
            for k in 0..10 {
                let mut qp = q.clone();
                qp[k] += h;
                let mut qm = q.clone();
                qm[k] -= h;
                let gp = weighted(&mut p, &qp);
                let gm = weighted(&mut p, &qm);
                for j in 0..10 {
                    let fd = (gp[j] - gm[j]) / (2.0 * h);
                    assert!(
                        (fd - hess[(j, k)]).abs() < 1e-7,
                        "{mode:?} (targets {targets}) H[{j},{k}] = {} vs {fd}",
                        hess[(j, k)]
                    );
                }
            }
        }
    }
}

#[test]
fn cost_gradient_and_curvature_never_use_another_xs_kinematics() {
    // The collocation keeps every node's kinematics from its last
    // `constraints` call, keyed on x's bits (and the mode and grasp
    // rotations), for the cost, gradient and curvature at the same x. At any
    // other x, after a call without Jacobians, or after the setup changed,
    // they evaluate afresh: the same numbers, to the bit, as right after the
    // constraints at that x and as a new problem's.
    let r = robot("robots/nao.yaml");
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    type Eval = (f64, Vec<f64>, Vec<(usize, usize, f64)>);
    let eval = |p: &mut Collocation, x: &[f64], con: &Constraints<Tag>, m: &Multipliers| -> Eval {
        let mut g = vec![0.0; x.len()];
        p.gradient(x, &mut g);
        let h = p.curvature(x, con, m);
        (p.cost(x), g, h)
    };
    for mode in [Mode::Exact, Mode::Normal, Mode::Rigid] {
        let s = setup(&r, 6, mode, Some(0.05));
        let x0 = Collocation::new(&r, s.clone()).interpolation();
        let mut near = || -> Vec<f64> {
            x0.iter()
                .map(|v| v + rng.random_range(-0.05..0.05))
                .collect()
        };
        let (x1, x2) = (near(), near());
        let mut p = Collocation::new(&r, s.clone());
        let mut con = Constraints::default();
        p.constraints(&x2, true, &mut con);
        let mut random =
            |n: usize| -> Vec<f64> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
        let m = Multipliers {
            eq: random(con.eq.len()),
            ineq: random(con.ineq.len()),
            cone: con.cones.iter().map(|c| random(c.rows.len())).collect(),
        };
        assert!(!m.ineq.is_empty(), "{mode:?}: collision rows to curve");
        let reference = eval(&mut p, &x2, &con, &m);
        let fresh = eval(&mut Collocation::new(&r, s.clone()), &x2, &con, &m);
        assert_eq!(fresh, reference, "{mode:?}: a new problem");
        let mut other = Constraints::default();
        p.constraints(&x1, true, &mut other);
        assert_eq!(eval(&mut p, &x2, &con, &m), reference, "{mode:?}: after x1");
        p.constraints(&x2, false, &mut other);
        assert_eq!(
            eval(&mut p, &x2, &con, &m),
            reference,
            "{mode:?}: no Jacobians"
        );
        // A changed grasp reference: the cached rotation errors are stale.
        p.constraints(&x2, true, &mut other);
        let turn = nalgebra::Rotation3::from_euler_angles(0.01, 0.02, 0.0);
        p.setup.grasp.rotation_left = turn * p.setup.grasp.rotation_left;
        let mut changed = s.clone();
        changed.grasp = p.setup.grasp.clone();
        let expected = eval(&mut Collocation::new(&r, changed), &x2, &con, &m);
        assert_eq!(eval(&mut p, &x2, &con, &m), expected, "{mode:?}: new grasp");
    }
}
