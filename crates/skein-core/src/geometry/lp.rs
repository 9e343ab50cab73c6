//! An exact low-dimensional linear program: Seidel's randomised incremental algorithm.
//!
//! maximise cᵀx subject to a_iᵀx ≤ b_i, for dimension n ≤ ~6 and a few hundred constraints,
//! in expected O(n!·m) time. Constraints are processed in a fixed pseudo-random order (seeded,
//! so results are deterministic); when the current optimum violates constraint i, the optimum
//! of the first i constraints lies on its hyperplane, so the problem is solved again in one
//! dimension less on that hyperplane (eliminating the variable with the largest coefficient).
//!
//! Problems must be bounded in the direction c: callers add a bounding box (every region in
//! skein lives in a bounded domain). Tolerances are relative to the constraint scale.

// Index loops mirror the algebra (rows, columns, eliminated variable) and are clearer here.
#![allow(clippy::needless_range_loop)]

/// Outcome of an LP.
#[derive(Debug, Clone, PartialEq)]
pub enum LpStatus {
    /// An optimal point and its value cᵀx.
    Optimal {
        /// The optimum.
        x: Vec<f64>,
        /// cᵀx.
        value: f64,
    },
    /// No point satisfies every constraint.
    Infeasible,
    /// The objective grows without bound (a constraint set without a bounding box).
    Unbounded,
}

/// Feasibility slack: a point with a_iᵀx ≤ b_i + FEAS_TOL·(1 + |b_i|) counts as feasible.
pub const FEAS_TOL: f64 = 1e-9;

/// Bound on |x_j| used internally to detect unbounded problems, before scaling.
const BIG: f64 = 1e9;

/// Largest number of variables.
pub const MAX_VARS: usize = 6;

type Row = [f64; MAX_VARS];

/// A constraint row·x ≤ rhs and `mag`, a bound on the magnitude of the terms that were summed
/// into `rhs`. A projected constraint's right-hand side is a difference of such terms, so its
/// rounding error is relative to `mag`, not to `rhs` (which may be ~0): a row parallel to the
/// plane it was projected on, carried from the ±10⁹ bounding box, has rhs ≈ −10⁻⁷ of pure
/// rounding and must not read as infeasible (regression: CI stop 26, a 4-D Chebyshev LP).
#[derive(Debug, Clone, Copy)]
struct Con {
    row: Row,
    rhs: f64,
    mag: f64,
}

/// Reusable buffers: one constraint list per recursion level, so the incremental algorithm
/// does not allocate per projected constraint (OpEn-style solver cache).
#[derive(Debug, Default, Clone)]
pub struct LpWorkspace {
    levels: Vec<Vec<Con>>,
    top: Vec<Con>,
}

/// maximise cᵀx s.t. `rows[i]·x ≤ b[i]`. `rows` are dense rows of length `c.len()` ≤ [`MAX_VARS`].
pub fn maximize(c: &[f64], rows: &[Vec<f64>], b: &[f64]) -> LpStatus {
    let mut ws = LpWorkspace::default();
    maximize_with(c, rows.iter().map(|r| r.as_slice()), b, &mut ws)
}

/// [`maximize`] with rows from an iterator and a reusable workspace.
pub fn maximize_with<'a>(
    c: &[f64],
    rows: impl Iterator<Item = &'a [f64]>,
    b: &[f64],
    ws: &mut LpWorkspace,
) -> LpStatus {
    let n = c.len();
    assert!((1..=MAX_VARS).contains(&n), "the LP supports 1..={MAX_VARS} variables");
    if ws.levels.len() < n {
        ws.levels.resize(n, Vec::new());
    }
    let mut top = std::mem::take(&mut ws.top);
    top.clear();
    // A big box keeps every sub-problem bounded; touching it means unbounded.
    for j in 0..n {
        let mut e = [0.0; MAX_VARS];
        e[j] = 1.0;
        top.push(Con { row: e, rhs: BIG, mag: BIG });
        e[j] = -1.0;
        top.push(Con { row: e, rhs: BIG, mag: BIG });
    }
    let nbox = top.len();
    let mut count = 0;
    for (r, bi) in rows.zip(b) {
        assert_eq!(r.len(), n, "row length differs from c");
        let mut row = [0.0; MAX_VARS];
        row[..n].copy_from_slice(r);
        top.push(Con { row, rhs: *bi, mag: bi.abs() });
        count += 1;
    }
    assert_eq!(count, b.len(), "rows and b differ in length");
    // Deterministic shuffle (xorshift) for the expected running time.
    let mut state = 0x9E37_79B9_7F4A_7C15u64 ^ count as u64;
    for i in (1..count).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        top.swap(nbox + i, nbox + (state % (i as u64 + 1)) as usize);
    }
    let mut cc = [0.0; MAX_VARS];
    cc[..n].copy_from_slice(c);
    let res = solve(&cc, n, &top, nbox, &mut ws.levels);
    ws.top = top;
    match res {
        None => LpStatus::Infeasible,
        Some(x) => {
            let x = x[..n].to_vec();
            if x.iter().any(|v| v.abs() >= BIG * (1.0 - 1e-9)) {
                LpStatus::Unbounded
            } else {
                let value = c.iter().zip(&x).map(|(a, b)| a * b).sum();
                LpStatus::Optimal { x, value }
            }
        }
    }
}

#[inline]
fn dot(a: &[f64], x: &[f64]) -> f64 {
    a.iter().zip(x).map(|(p, q)| p * q).sum()
}

#[inline]
fn violated(c: &Con, n: usize, x: &[f64]) -> bool {
    let (a, x) = (&c.row[..n], &x[..n]);
    let scale = 1.0 + c.mag + a.iter().zip(x).map(|(p, q)| (p * q).abs()).sum::<f64>();
    dot(a, x) > c.rhs + FEAS_TOL * scale
}

/// Solves max cᵀx over `cons` in n variables, whose first `nbox` entries are a bounding box
/// that is always satisfied by the initial point. `levels[k]` is scratch for k variables.
fn solve(c: &Row, n: usize, cons: &[Con], nbox: usize, levels: &mut [Vec<Con>]) -> Option<Row> {
    if n == 1 {
        return solve_1d(c[0], cons);
    }
    // Optimum of the box alone (the box constraints come first; they bound every coordinate).
    let mut x = initial_point(c, n, &cons[..nbox]);
    for i in nbox..cons.len() {
        let (a, b, b_mag) = (&cons[i].row, cons[i].rhs, cons[i].mag);
        if !violated(&cons[i], n, &x) {
            continue;
        }
        // Restrict to a·x = b: eliminate x_k with the largest |a_k|.
        let k = (0..n).max_by(|&p, &q| a[p].abs().total_cmp(&a[q].abs())).expect("n >= 1");
        if a[k].abs() < 1e-300 {
            // 0·x ≤ b with b < 0: infeasible.
            return None;
        }
        // x_k = (b − Σ_{j≠k} a_j x_j) / a_k
        let project = |row: &Row| -> (Row, f64, f64) {
            let f = row[k] / a[k];
            let mut r = [0.0; MAX_VARS];
            let mut q = 0;
            for j in 0..n {
                if j != k {
                    r[q] = row[j] - f * a[j];
                    q += 1;
                }
            }
            (r, f * b, f.abs() * b_mag)
        };
        let (c_red, _, _) = project(c);
        // In the sub-problem the box rows are no longer a box: re-box it (scratch of level n−1).
        let (below, _) = levels.split_at_mut(n - 1);
        let mut sub = std::mem::take(&mut below[n - 2]);
        sub.clear();
        for j in 0..n - 1 {
            let mut e = [0.0; MAX_VARS];
            e[j] = 1.0;
            sub.push(Con { row: e, rhs: BIG * 4.0, mag: BIG * 4.0 });
            e[j] = -1.0;
            sub.push(Con { row: e, rhs: BIG * 4.0, mag: BIG * 4.0 });
        }
        let sub_box = sub.len();
        for con in &cons[..i] {
            let (r, off, off_mag) = project(&con.row);
            sub.push(Con { row: r, rhs: con.rhs - off, mag: con.mag + off_mag });
        }
        let y = solve(&c_red, n - 1, &sub, sub_box, below);
        below[n - 2] = sub;
        let y = y?;
        let mut full = [0.0; MAX_VARS];
        let mut q = 0;
        let mut acc = 0.0;
        for j in 0..n {
            if j != k {
                full[j] = y[q];
                acc += a[j] * y[q];
                q += 1;
            }
        }
        full[k] = (b - acc) / a[k];
        x = full;
    }
    Some(x)
}

fn initial_point(c: &Row, n: usize, bx: &[Con]) -> Row {
    let mut x = [0.0; MAX_VARS];
    for con in bx {
        let row = &con.row;
        for j in 0..n {
            if row[j] != 0.0 && (row[j] > 0.0) == (c[j] > 0.0) && c[j] != 0.0 {
                x[j] = con.rhs / row[j];
            }
        }
    }
    x
}

/// max c·x over a_i x ≤ b_i in one dimension.
fn solve_1d(c: f64, cons: &[Con]) -> Option<Row> {
    // Each bound with its rounding allowance (the rhs's error over |a|).
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut lo_tol, mut hi_tol) = (0.0, 0.0);
    for con in cons {
        let (a, b) = (con.row[0], con.rhs);
        let scale = 1.0 + con.mag;
        // A zero row is judged by the size of its rhs; whether it is feasible, by the rhs's
        // rounding allowance.
        if a.abs() <= 1e-14 * (1.0 + b.abs()) {
            if b < -FEAS_TOL * scale {
                return None;
            }
        } else if a > 0.0 {
            if b / a < hi {
                (hi, hi_tol) = (b / a, FEAS_TOL * scale / a);
            }
        } else if b / a > lo {
            (lo, lo_tol) = (b / a, FEAS_TOL * scale / -a);
        }
    }
    if lo > hi + lo_tol + hi_tol + FEAS_TOL * (1.0 + lo.abs().max(hi.abs()).min(1e12)) {
        return None;
    }
    let x = if c > 0.0 {
        hi
    } else if c < 0.0 || lo.is_finite() {
        lo
    } else if hi.is_finite() {
        hi
    } else {
        0.0
    };
    let mut out = [0.0; MAX_VARS];
    out[0] = if x.is_finite() {
        x
    } else if c >= 0.0 {
        BIG * 4.0
    } else {
        -BIG * 4.0
    };
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opt(s: LpStatus) -> (Vec<f64>, f64) {
        match s {
            LpStatus::Optimal { x, value } => (x, value),
            other => panic!("not optimal: {other:?}"),
        }
    }

    #[test]
    fn unit_square_corner() {
        let rows = vec![vec![1.0, 0.0], vec![-1.0, 0.0], vec![0.0, 1.0], vec![0.0, -1.0]];
        let b = vec![1.0, 0.0, 1.0, 0.0];
        let (x, v) = opt(maximize(&[1.0, 1.0], &rows, &b));
        assert!((x[0] - 1.0).abs() < 1e-12 && (x[1] - 1.0).abs() < 1e-12 && (v - 2.0).abs() < 1e-12);
    }

    #[test]
    fn infeasible_and_unbounded() {
        let rows = vec![vec![1.0, 0.0], vec![-1.0, 0.0]];
        assert_eq!(maximize(&[0.0, 1.0], &rows, &[1.0, -2.0]), LpStatus::Infeasible);
        assert_eq!(maximize(&[0.0, 1.0], &rows, &[1.0, 1.0]), LpStatus::Unbounded);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 300, ..Default::default() })]
        /// Random bounded LPs in 2–5 dimensions: the optimum is feasible, and no vertex of the
        /// box-plus-cuts found by a brute-force check beats it (checked by comparing with the
        /// best of many random feasible points).
        #[test]
        fn random_bounded_lps(n in 2usize..6, m in 1usize..40, seed in 0u64..u64::MAX) {
            let mut s = seed | 1;
            let mut rnd = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s as f64 / u64::MAX as f64) * 2.0 - 1.0 };
            let mut rows = Vec::new();
            let mut b = Vec::new();
            for j in 0..n {
                let mut e = vec![0.0; n]; e[j] = 1.0; rows.push(e.clone()); b.push(1.0);
                e[j] = -1.0; rows.push(e); b.push(1.0);
            }
            for _ in 0..m {
                let a: Vec<f64> = (0..n).map(|_| rnd()).collect();
                rows.push(a); b.push(0.2 + rnd().abs());   // contains the origin
            }
            let c: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let (x, v) = opt(maximize(&c, &rows, &b));
            for (r, bi) in rows.iter().zip(&b) {
                proptest::prop_assert!(dot(r, &x) <= bi + 1e-7);
            }
            // No random feasible point is better.
            for _ in 0..2000 {
                let y: Vec<f64> = (0..n).map(|_| rnd()).collect();
                if rows.iter().zip(&b).all(|(r, bi)| dot(r, &y) <= *bi) {
                    proptest::prop_assert!(dot(&c, &y) <= v + 1e-7);
                }
            }
        }
    }

    /// Regression (CI, stop 26): the Chebyshev LP of a normalised 4-D IRIS polytope (ball of
    /// radius 1 around (5, 2.16, 1, 1)) was reported infeasible.
    #[test]
    fn regression_chebyshev_lp_of_a_normalised_4d_polytope_was_reported_infeasible() {
        let faces: [([f64; 4], f64); 11] = [
            ([1.0, 0.0, 0.0, 0.0], 6.0),
            ([-1.0, -0.0, -0.0, -0.0], -0.0),
            ([0.0, 1.0, 0.0, 0.0], 5.0),
            ([-0.0, -1.0, -0.0, -0.0], -0.0),
            ([0.0, 0.0, 1.0, 0.0], 2.0),
            ([-0.0, -0.0, -1.0, -0.0], -0.0),
            ([0.0, 0.0, 0.0, 1.0], 2.0),
            ([-0.0, -0.0, -0.0, -1.0], -0.0),
            ([0.0, -0.5737028911256616, -0.8190634851548793, 0.0], -0.9682970377169596),
            ([-0.7883550257551212, -0.5897541242352625, 0.0, 0.17517541583835636], -4.038969192274622),
            ([-0.7487291257799026, 0.5973666209001589, -0.28732876020890913, 0.0], -1.0740432319845767),
        ];
        // The last column is ‖a‖ as nalgebra computes it (rounding matters here).
        let norms = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.9999999999999999, 1.0000000000000002, 1.0];
        let mut rows: Vec<Vec<f64>> =
            faces.iter().zip(norms).map(|((a, _), n)| a.iter().copied().chain([n]).collect()).collect();
        let mut b: Vec<f64> = faces.iter().map(|f| f.1).collect();
        rows.push(vec![0.0, 0.0, 0.0, 0.0, -1.0]);
        b.push(0.0);
        let (x, v) = opt(maximize(&[0.0, 0.0, 0.0, 0.0, 1.0], &rows, &b));
        assert!((v - 1.0).abs() < 1e-9, "radius {v} at {x:?}");
        for (r, bi) in rows.iter().zip(&b) {
            assert!(dot(r, &x) <= bi + 1e-9);
        }
    }
    /// Regression (CI stop 26, the 3-D half): the Chebyshev LP of a normalised IRIS polytope
    /// whose seed (3.548, 4.389, 0.164) lies strictly inside was reported infeasible.
    #[test]
    fn regression_chebyshev_lp_of_a_normalised_3d_polytope_was_reported_infeasible() {
        // (a, ‖a‖ as nalgebra computes it) and b.
        let faces: [([f64; 4], f64); 14] = [
            ([1.0, 0.0, 0.0, 1.0], 6.0),
            ([-1.0, -0.0, -0.0, 1.0], -0.0),
            ([0.0, 1.0, 0.0, 1.0], 5.0),
            ([-0.0, -1.0, -0.0, 1.0], -0.0),
            ([0.0, 0.0, 1.0, 1.0], 2.0),
            ([-0.0, -0.0, -1.0, 1.0], -0.0),
            ([-0.16473588092987324, -0.9863377157618269, 0.0, 0.9999999999999999], -2.330327071350843),
            ([-0.2339560881054116, -0.18168546295058746, -0.9551203805755815, 1.0], -1.6423394659778434),
            ([-0.12087465350814787, -0.901700979065291, -0.41512005792539197, 0.9999999999999999], -2.420188218115108),
            ([0.0, -0.9999999984915579, -5.492617143189995e-5, 1.0], -1.6288892469851435),
            ([0.3897654557408541, 0.11523680250876871, 0.9136757460164298, 1.0], 3.511995401364876),
            ([-0.7919167563359893, 0.6106290617341148, 0.0, 1.0], -0.05240386501090869),
            ([-0.485440953186831, -0.8742694555850965, 0.0, 1.0], -4.801083131675365),
            ([0.0, 0.9001226185097737, 0.4356366279907009, 1.0], 4.13751090485899),
        ];
        let mut rows: Vec<Vec<f64>> = faces.iter().map(|(a, _)| a.to_vec()).collect();
        let mut b: Vec<f64> = faces.iter().map(|f| f.1).collect();
        rows.push(vec![0.0, 0.0, 0.0, -1.0]);
        b.push(0.0);
        let seed = [3.5480805922083523, 4.389126919490881, 0.16441153817760695];
        let slack = faces
            .iter()
            .map(|(a, b)| b - a[..3].iter().zip(&seed).map(|(p, q)| p * q).sum::<f64>())
            .fold(f64::INFINITY, f64::min);
        assert!(slack > 0.0);
        let (x, v) = opt(maximize(&[0.0, 0.0, 0.0, 1.0], &rows, &b));
        assert!(v >= slack - 1e-9, "radius {v} at {x:?}, the seed has {slack}");
        for (r, bi) in rows.iter().zip(&b) {
            assert!(dot(r, &x) <= bi + 1e-9);
        }
    }
}
