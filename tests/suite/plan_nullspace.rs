//! The null-space KKT solve (`plan::nullspace`) against a dense LU solve of
//! the same KKT matrix: random block-structured systems, the peer
//! problem's systems along the SQP's path, a second right-hand side on the
//! same factorisation (the second-order correction), and the structures it
//! refuses.

use padgrip::plan::collocation::{Collocation, Setup};
use padgrip::plan::nullspace::{Fallback, NullSpace};
use padgrip::plan::sqp::{Constraints, Multipliers, Problem, Rows};
use padgrip::robot::Robot;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Triplets = Vec<(usize, usize, f64)>;

/// Dense LU with partial pivoting: A⁻¹ b.
fn dense_solve(mut a: Vec<Vec<f64>>, mut x: Vec<f64>) -> Vec<f64> {
    let n = x.len();
    for k in 0..n {
        let p = (k..n)
            .max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))
            .unwrap();
        a.swap(k, p);
        x.swap(k, p);
        let (top, below) = a.split_at_mut(k + 1);
        let pivot = &top[k];
        for (i, row) in below.iter_mut().enumerate() {
            let f = row[k] / pivot[k];
            if f != 0.0 {
                for (rj, pj) in row[k..].iter_mut().zip(&pivot[k..]) {
                    *rj -= f * pj;
                }
                x[k + 1 + i] -= f * x[k];
            }
        }
    }
    for k in (0..n).rev() {
        let s: f64 = (k + 1..n).map(|j| a[k][j] * x[j]).sum();
        x[k] = (x[k] - s) / a[k][k];
    }
    x
}

/// The dense KKT matrix [H Jᵀ; J 0] of upper-triangle (or any one
/// triangle's) Hessian triplets and the rows' gradients.
fn dense_kkt<T>(hess: &[(usize, usize, f64)], n: usize, eq: &Rows<T>) -> Vec<Vec<f64>> {
    let dim = n + eq.len();
    let mut k = vec![vec![0.0; dim]; dim];
    for &(r, c, v) in hess {
        k[r][c] += v;
        if r != c {
            k[c][r] += v;
        }
    }
    for i in 0..eq.len() {
        for (c, v) in eq.entries(i) {
            k[n + i][c] += v;
            k[c][n + i] += v;
        }
    }
    k
}

/// The null-space solution of K x = [a; b] against the dense one: every
/// entry to `tol` of the solution's largest, and the returned residual
/// (K's, to round-off) against one computed densely here.
fn check<T>(
    ns: &mut NullSpace,
    hess: &[(usize, usize, f64)],
    n: usize,
    eq: &Rows<T>,
    a: &[f64],
    b: &[f64],
    tol: f64,
) {
    let k = dense_kkt(hess, n, eq);
    let mut rhs = a.to_vec();
    rhs.extend_from_slice(b);
    let want = dense_solve(k.clone(), rhs.clone());
    let (mut p, mut l, mut r) = (vec![0.0; n], vec![0.0; eq.len()], vec![0.0; rhs.len()]);
    let err = ns.solve(a, b, &mut p, &mut l, &mut r);
    let got: Vec<f64> = p.iter().chain(&l).copied().collect();
    let scale = want.iter().fold(1.0f64, |s, v| s.max(v.abs()));
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert!(
            (g - w).abs() <= tol * scale,
            "entry {i} of {}: {g} vs {w}",
            got.len()
        );
    }
    let rscale = rhs.iter().fold(1.0f64, |s, v| s.max(v.abs()));
    let mut dense_err = 0.0f64;
    for (i, row) in k.iter().enumerate() {
        let kx: f64 = row.iter().zip(&got).map(|(x, y)| x * y).sum();
        dense_err = dense_err.max((rhs[i] - kx).abs());
        assert!((r[i] - (rhs[i] - kx)).abs() <= 1e-12 * rscale);
    }
    assert!(err <= 1e-12 * rscale, "residual {err}");
    assert!(dense_err <= 1e-12 * rscale, "dense residual {dense_err}");
}

/// A random system shaped like the SQP's: `blocks` nodes of `nv` variables
/// (dense SPD node blocks B Bᵀ + I, diagonal couplings to the next two
/// nodes as the cost's second differences give), `nr(k)` rows on node k's
/// variables (some entries left out, a strong one on variable r so the
/// rows stay independent).
fn random_system(
    rng: &mut ChaCha8Rng,
    blocks: usize,
    nv: usize,
    nr: impl Fn(usize) -> usize,
) -> (Triplets, Rows<usize>) {
    let mut hess = Vec::new();
    for k in 0..blocks {
        let b: Vec<f64> = (0..nv * nv).map(|_| rng.random_range(-1.0..1.0)).collect();
        for i in 0..nv {
            for j in i..nv {
                let mut s: f64 = (0..nv).map(|t| b[i * nv + t] * b[j * nv + t]).sum();
                if i == j {
                    s += 1.0;
                }
                hess.push((k * nv + i, k * nv + j, s));
            }
        }
        for step in 1..=2 {
            if k + step < blocks {
                for j in 0..nv {
                    let v = rng.random_range(-0.3..0.3);
                    hess.push((k * nv + j, (k + step) * nv + j, v));
                    // The coupling's diagonal dominance (H stays PD).
                    hess.push((k * nv + j, k * nv + j, 0.6));
                    hess.push(((k + step) * nv + j, (k + step) * nv + j, 0.6));
                }
            }
        }
    }
    let mut eq = Rows::default();
    for k in 0..blocks {
        for r in 0..nr(k) {
            let entries: Vec<(usize, f64)> = (0..nv)
                .filter_map(|j| {
                    if j == r {
                        Some((k * nv + j, 4.0 + rng.random_range(-1.0..1.0)))
                    } else if rng.random_range(0.0..1.0) < 0.7 {
                        Some((k * nv + j, rng.random_range(-1.0..1.0)))
                    } else {
                        None
                    }
                })
                .collect();
            eq.push(0.0, k, entries);
        }
    }
    (hess, eq)
}

fn random_vec(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

#[test]
fn null_space_solves_match_a_dense_solve_on_random_block_systems() {
    // 40 systems: 1–12 nodes of 1–10 variables, 0..min(nv, 9) rows each
    // (square blocks, nodes without rows, variables no row touches), and a
    // second right-hand side on the same factorisation. Required: 1e-9 of
    // the largest entry, residual ≤ 1e-12 of the right-hand side.
    let mut rng = ChaCha8Rng::seed_from_u64(0x6e75_6c6c);
    let mut ns = NullSpace::default();
    for trial in 0..40 {
        let blocks = rng.random_range(1..=12);
        let nv = rng.random_range(1..=10);
        let rows: Vec<usize> = (0..blocks)
            .map(|_| rng.random_range(0..=nv.min(9)))
            .collect();
        let (hess, eq) = random_system(&mut rng, blocks, nv, |k| rows[k]);
        let n = blocks * nv;
        ns.factor(&hess, n, &eq)
            .unwrap_or_else(|e| panic!("trial {trial}: {e:?}"));
        assert_eq!(ns.reduced_dim(), n - eq.len(), "trial {trial}");
        for _ in 0..2 {
            let (a, b) = (random_vec(&mut rng, n), random_vec(&mut rng, eq.len()));
            check(&mut ns, &hess, n, &eq, &a, &b, 1e-9);
        }
    }
}

#[test]
fn a_row_spanning_two_nodes_merges_their_blocks() {
    // 6 nodes of 10 variables, 7 rows each, plus one row on nodes 2 and 3:
    // one block of 20 variables and 15 rows, still solved exactly.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (hess, mut eq) = random_system(&mut rng, 6, 10, |_| 7);
    eq.push(0.0, 99, [(25, 1.0), (31, -0.5), (38, 2.0)]);
    let n = 60;
    let mut ns = NullSpace::default();
    ns.factor(&hess, n, &eq).unwrap();
    assert_eq!(ns.row_blocks(), (5, 20));
    assert_eq!(ns.reduced_dim(), 60 - 43);
    let (a, b) = (random_vec(&mut rng, n), random_vec(&mut rng, eq.len()));
    check(&mut ns, &hess, n, &eq, &a, &b, 1e-9);
}

#[test]
fn structures_the_null_space_solve_refuses() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut ns = NullSpace::default();
    // A row with no entries.
    let (hess, mut eq) = random_system(&mut rng, 3, 10, |_| 7);
    eq.push(0.0, 99, std::iter::empty());
    assert_eq!(ns.factor(&hess, 30, &eq), Err(Fallback::EmptyRow));
    // A row spanning square nodes (10 rows on 10 variables each): 21 rows
    // on 20 variables.
    let (hess, mut eq) = random_system(&mut rng, 3, 10, |_| 10);
    eq.push(0.0, 99, [(5, 1.0), (12, 1.0)]);
    assert_eq!(ns.factor(&hess, 30, &eq), Err(Fallback::Overdetermined));
    // Rows chaining every node to the next: one block of 60 variables.
    let (hess, mut eq) = random_system(&mut rng, 6, 10, |_| 7);
    for k in 0..5 {
        eq.push(0.0, 99, [(10 * k + 9, 1.0), (10 * k + 10, 1.0)]);
    }
    assert_eq!(ns.factor(&hess, 60, &eq), Err(Fallback::WideBlock));
    // A row repeated (scaled) on one node: R's last pivot at round-off.
    let (hess, mut eq) = random_system(&mut rng, 3, 10, |_| 7);
    let row: Vec<(usize, f64)> = eq.entries(8).map(|(c, v)| (c, 3.0 * v)).collect();
    eq.push(0.0, 99, row);
    assert_eq!(ns.factor(&hess, 30, &eq), Err(Fallback::RankDeficient));
    // Nearly dependent: the row plus 1e-10 of another (|R| ratio ~1e-10).
    let (hess, mut eq) = random_system(&mut rng, 3, 10, |_| 7);
    let mut row: Vec<(usize, f64)> = eq.entries(8).collect();
    row.extend(eq.entries(9).map(|(c, v)| (c, 1e-10 * v)));
    eq.push(0.0, 99, row);
    assert_eq!(ns.factor(&hess, 30, &eq), Err(Fallback::RankDeficient));
    // H zero on a block's null space: the reduced system is singular.
    let (mut hess, eq) = random_system(&mut rng, 3, 10, |_| 7);
    hess.retain(|&(r, c, _)| r >= 10 && c >= 10);
    assert_eq!(ns.factor(&hess, 30, &eq), Err(Fallback::Indefinite));
    // No rows, an arrow Hessian (variable 0 coupled to all): the reduced
    // system (H itself) has a full envelope.
    let n = 200;
    let mut hess: Vec<(usize, usize, f64)> = (0..n).map(|j| (j, j, 4.0)).collect();
    hess.extend((1..n).map(|j| (0, j, 0.01)));
    let eq = Rows::<usize>::default();
    assert_eq!(ns.factor(&hess, n, &eq), Err(Fallback::WideBand));
    // After a refusal the same storage factors a good system again.
    let (hess, eq) = random_system(&mut rng, 4, 10, |_| 7);
    ns.factor(&hess, 40, &eq).unwrap();
    let (a, b) = (random_vec(&mut rng, 40), random_vec(&mut rng, eq.len()));
    check(&mut ns, &hess, 40, &eq, &a, &b, 1e-9);
}

#[test]
fn null_space_solves_match_a_dense_solve_on_the_peer_problem() {
    // The Newton systems along a pure Newton iteration on the peer
    // problem (the first with the cost Hessian alone, then with the exact
    // curvature at the last multipliers), each also with the
    // second-order-correction right-hand side h(x + p) − J p on the same
    // factorisation. Required: 1e-9 of the largest entry.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot = Robot::load(&root.join("tasks/bench/peer_nao.yaml")).unwrap();
    let mut p = Collocation::new(&robot, Setup::peer(&robot, 12));
    let n = p.dim();
    let cost_hess = p.hessian();
    let mut x = p.interpolation();
    let mut lambda: Option<Vec<f64>> = None;
    let mut ns = NullSpace::default();
    let mut systems = 0;
    for _ in 0..8 {
        let mut con = Constraints::default();
        p.constraints(&x, true, &mut con);
        let mut grad = vec![0.0; n];
        p.gradient(&x, &mut grad);
        let mut hess = cost_hess.clone();
        if let Some(l) = &lambda {
            let m = Multipliers {
                eq: l.clone(),
                ineq: vec![0.0; con.ineq.len()],
                cone: con.cones.iter().map(|c| vec![0.0; c.rows.len()]).collect(),
            };
            hess.extend(p.curvature(&x, &con, &m));
        }
        ns.factor(&hess, n, &con.eq).expect("null-space structure");
        assert_eq!(ns.reduced_dim(), 10 * 3);
        assert!(ns.r_ratio() > 1e-3, "R ratio {}", ns.r_ratio());
        let a: Vec<f64> = grad.iter().map(|g| -g).collect();
        let b: Vec<f64> = con.eq.value.iter().map(|h| -h).collect();
        check(&mut ns, &hess, n, &con.eq, &a, &b, 1e-9);
        let m = con.eq.len();
        let (mut step, mut l, mut r) = (vec![0.0; n], vec![0.0; m], vec![0.0; n + m]);
        ns.solve(&a, &b, &mut step, &mut l, &mut r);
        // The second-order correction's right-hand side.
        let xs: Vec<f64> = x.iter().zip(&step).map(|(u, v)| u + v).collect();
        let mut trial = Constraints::default();
        p.constraints(&xs, false, &mut trial);
        let shifted: Vec<f64> = (0..m)
            .map(|i| {
                let jp: f64 = con.eq.entries(i).map(|(c, v)| v * step[c]).sum();
                -(trial.eq.value[i] - jp)
            })
            .collect();
        check(&mut ns, &hess, n, &con.eq, &a, &shifted, 1e-9);
        systems += 1;
        x = xs;
        lambda = Some(l);
        if step.iter().fold(0.0f64, |s, v| s.max(v.abs())) < 1e-12 {
            break;
        }
    }
    assert!(systems >= 4, "{systems} systems");
}
