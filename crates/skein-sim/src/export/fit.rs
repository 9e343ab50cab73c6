//! Piecewise 7th-order polynomials fitted to a sampled flight (for the Crazyflie's trajectory
//! memory, which holds about 31 such pieces).
//!
//! Per axis, over K pieces of equal duration T on [t₀, t₁], each piece
//! p_k(u) = Σ_{m=0}^{7} c_{k,m} u^m in local time u ∈ [0, T]. The coefficients minimise
//!
//! ```text
//! Σ_s ‖p(t_s) − p_s‖² + w_v² ‖ṗ(t_s) − v_s‖² + w_a² ‖p̈(t_s) − a_s‖² + w_j² ‖p⃛(t_s) − j_s‖²
//! ```
//!
//! over the samples s, subject to position, velocity, acceleration and jerk continuity at the
//! K − 1 joints and the sampled position, velocity and acceleration at t₀ and t₁ (an equality-
//! constrained least-squares problem, solved through its KKT system; the normal matrix is
//! block-diagonal per piece). Time inside a piece is scaled to [0, 1] for the solve and the
//! coefficients converted back to seconds.

use nalgebra::DMatrix;

/// Weight of the velocity residual (s): 1 m/s of error counts as 5 cm.
const W_V: f64 = 0.05;
/// Weight of the acceleration residual (s²).
const W_A: f64 = 0.01;
/// Weight of the jerk residual (s³): it keeps the polynomials' jerk near the flown one, whose
/// steps (a planner's bang-bang profile) a smooth fit otherwise overshoots.
const W_J: f64 = 0.002;

/// One piece: its duration (s) and, per axis x, y, z, the coefficients of u⁰ … u⁷ in local
/// time u (s), so that position is in m.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// Duration, s.
    pub duration: f64,
    /// Coefficients per axis, ascending powers of local time.
    pub coeffs: [[f64; 8]; 3],
}

/// A flight as pieces from `start` (s).
#[derive(Debug, Clone, PartialEq)]
pub struct Polynomials {
    /// Time of the first piece's start, s.
    pub start: f64,
    /// The pieces, in order.
    pub pieces: Vec<Piece>,
}

/// One sample of the flight to fit: time (s), position (m), velocity (m/s), acceleration
/// (m/s²), jerk (m/s³).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Position, m.
    pub p: [f64; 3],
    /// Velocity, m/s.
    pub v: [f64; 3],
    /// Acceleration, m/s².
    pub a: [f64; 3],
    /// Jerk (held from t), m/s³.
    pub j: [f64; 3],
}

/// The d-th derivative of Σ c_m u^m at local time u.
pub fn eval(c: &[f64; 8], u: f64, d: usize) -> f64 {
    let mut s = 0.0;
    for m in (d..8).rev() {
        let mut f = 1.0;
        for q in 0..d {
            f *= (m - q) as f64;
        }
        s = s * u + f * c[m];
    }
    // Horner: s = Σ_{m≥d} m!/(m−d)! c_m u^{m−d}.
    s
}

impl Polynomials {
    /// End time, s.
    pub fn end(&self) -> f64 {
        self.start + self.pieces.iter().map(|p| p.duration).sum::<f64>()
    }

    /// Position (d = 0), velocity, acceleration or jerk (d = 3) at time t (s), clamped to the
    /// pieces' span.
    pub fn at(&self, t: f64, d: usize) -> [f64; 3] {
        let mut u = t - self.start;
        for (k, p) in self.pieces.iter().enumerate() {
            if u <= p.duration || k + 1 == self.pieces.len() {
                let u = u.clamp(0.0, p.duration);
                return [eval(&p.coeffs[0], u, d), eval(&p.coeffs[1], u, d), eval(&p.coeffs[2], u, d)];
            }
            u -= p.duration;
        }
        [0.0; 3]
    }
}

/// Row of the d-th derivative basis at scaled time τ ∈ [0, 1] of a piece of duration T:
/// d^d/dt^d τ^m = m!/(m−d)! τ^{m−d} / T^d.
fn basis(tau: f64, d: usize, t_len: f64) -> [f64; 8] {
    let mut r = [0.0; 8];
    for (m, r) in r.iter_mut().enumerate().skip(d) {
        let mut f = 1.0;
        for q in 0..d {
            f *= (m - q) as f64;
        }
        *r = f * tau.powi((m - d) as i32) / t_len.powi(d as i32);
    }
    r
}

/// Fits `k` pieces of equal duration to `samples` (in time order, at least two, spanning a
/// positive time). `None` if the system is singular.
pub fn fit(samples: &[Sample], k: usize) -> Option<Polynomials> {
    let (first, last) = (samples.first()?, samples.last()?);
    let span = last.t - first.t;
    if k == 0 || span.is_nan() || span <= 0.0 {
        return None;
    }
    let t_len = span / k as f64;
    let n = 8 * k;
    let joints = k - 1;
    let m = 6 + 4 * joints;
    let mut kkt = DMatrix::<f64>::zeros(n + m, n + m);
    let mut rhs = DMatrix::<f64>::zeros(n + m, 3);
    // Normal equations, block per piece.
    for s in samples {
        let x = ((s.t - first.t) / t_len).max(0.0);
        let piece = (x.floor() as usize).min(k - 1);
        let tau = (x - piece as f64).clamp(0.0, 1.0);
        let o = 8 * piece;
        for (d, w, target) in [(0, 1.0, s.p), (1, W_V, s.v), (2, W_A, s.a), (3, W_J, s.j)] {
            let row = basis(tau, d, t_len);
            for i in 0..8 {
                for j in 0..8 {
                    kkt[(o + i, o + j)] += w * w * row[i] * row[j];
                }
                for (axis, value) in target.iter().enumerate() {
                    rhs[(o + i, axis)] += w * w * row[i] * value;
                }
            }
        }
    }
    // Equality constraints, rows n.. of the KKT matrix (and their transposes).
    let mut c = 0;
    let mut constrain = |kkt: &mut DMatrix<f64>, rhs: &mut DMatrix<f64>, terms: &[(usize, [f64; 8])], d: [f64; 3]| {
        for &(offset, row) in terms {
            for (j, v) in row.iter().enumerate() {
                kkt[(n + c, offset + j)] += v;
                kkt[(offset + j, n + c)] += v;
            }
        }
        for axis in 0..3 {
            rhs[(n + c, axis)] = d[axis];
        }
        c += 1;
    };
    for (d, value) in [(0, first.p), (1, first.v), (2, first.a)] {
        constrain(&mut kkt, &mut rhs, &[(0, basis(0.0, d, t_len))], value);
    }
    for (d, value) in [(0, last.p), (1, last.v), (2, last.a)] {
        constrain(&mut kkt, &mut rhs, &[(8 * (k - 1), basis(1.0, d, t_len))], value);
    }
    for j in 0..joints {
        for d in 0..4 {
            let mut after = basis(0.0, d, t_len);
            after.iter_mut().for_each(|v| *v = -*v);
            constrain(&mut kkt, &mut rhs, &[(8 * j, basis(1.0, d, t_len)), (8 * (j + 1), after)], [0.0; 3]);
        }
    }
    // A piece without samples (or with too few) is held by the constraints and this tiny ridge.
    for i in 0..n {
        kkt[(i, i)] += 1e-12;
    }
    let sol = kkt.lu().solve(&rhs)?;
    let pieces = (0..k)
        .map(|piece| {
            let mut coeffs = [[0.0; 8]; 3];
            for (axis, c) in coeffs.iter_mut().enumerate() {
                for (mm, v) in c.iter_mut().enumerate() {
                    // τ = u / T: the coefficient of u^m is that of τ^m over T^m.
                    *v = sol[(8 * piece + mm, axis)] / t_len.powi(mm as i32);
                }
            }
            Piece { duration: t_len, coeffs }
        })
        .collect::<Vec<_>>();
    let ok = pieces.iter().all(|p| p.coeffs.iter().flatten().all(|v| v.is_finite()));
    ok.then_some(Polynomials { start: first.t, pieces })
}

impl Polynomials {
    /// The same path flown `scale` times slower (scale ≥ 1), time measured from `t0` (s):
    /// durations × scale, the coefficient of u^m over scale^m, so that ‖v‖, ‖a‖, ‖j‖ shrink by
    /// scale, scale², scale³.
    pub fn slowed(&self, scale: f64, t0: f64) -> Polynomials {
        let pieces = self
            .pieces
            .iter()
            .map(|p| {
                let mut coeffs = p.coeffs;
                for c in coeffs.iter_mut() {
                    for (m, v) in c.iter_mut().enumerate() {
                        *v /= scale.powi(m as i32);
                    }
                }
                Piece { duration: p.duration * scale, coeffs }
            })
            .collect();
        Polynomials { start: t0 + (self.start - t0) * scale, pieces }
    }
}

/// The largest distance (m) between the fitted position and the samples'.
pub fn max_error(poly: &Polynomials, samples: &[Sample]) -> f64 {
    samples
        .iter()
        .map(|s| {
            let p = poly.at(s.t, 0);
            ((p[0] - s.p[0]).powi(2) + (p[1] - s.p[1]).powi(2) + (p[2] - s.p[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// The largest ‖v‖, ‖a‖, ‖j‖ of the fitted polynomials over a dense grid (`rate` Hz, and every
/// piece's ends).
pub fn peaks(poly: &Polynomials, rate: f64) -> [f64; 3] {
    let mut out = [0.0f64; 3];
    let mut at = |t: f64| {
        for (d, o) in out.iter_mut().enumerate() {
            let v = poly.at(t, d + 1);
            *o = o.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
        }
    };
    let (a, b) = (poly.start, poly.end());
    let steps = ((b - a) * rate).ceil().max(1.0) as usize;
    for i in 0..=steps {
        at(a + (b - a) * i as f64 / steps as f64);
    }
    let mut t = a;
    for p in &poly.pieces {
        at(t);
        t += p.duration;
        at(t - 1e-9);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sampled(f: impl Fn(f64) -> [[f64; 3]; 4], t1: f64, rate: f64) -> Vec<Sample> {
        let n = (t1 * rate) as usize;
        (0..=n)
            .map(|i| {
                let t = i as f64 / rate;
                let [p, v, a, j] = f(t);
                Sample { t, p, v, a, j }
            })
            .collect()
    }

    #[test]
    fn the_derivative_evaluation_matches_the_power_rule() {
        let c = [1.0, 2.0, 3.0, 4.0, 0.0, 0.0, 0.0, 1.0];
        let u = 0.7f64;
        assert!((eval(&c, u, 0) - (1.0 + 2.0 * u + 3.0 * u * u + 4.0 * u.powi(3) + u.powi(7))).abs() < 1e-12);
        assert!((eval(&c, u, 1) - (2.0 + 6.0 * u + 12.0 * u * u + 7.0 * u.powi(6))).abs() < 1e-12);
        assert!((eval(&c, u, 3) - (24.0 + 210.0 * u.powi(4))).abs() < 1e-12);
    }

    #[test]
    fn a_cubic_is_fitted_exactly_by_one_piece() {
        let s = sampled(
            |t| [[t * t * t, 1.0 - t, 2.0], [3.0 * t * t, -1.0, 0.0], [6.0 * t, 0.0, 0.0], [6.0, 0.0, 0.0]],
            2.0,
            50.0,
        );
        let p = fit(&s, 1).unwrap();
        assert!(max_error(&p, &s) < 1e-9, "{}", max_error(&p, &s));
        assert!((p.at(1.0, 3)[0] - 6.0).abs() < 1e-6);
    }

    #[test]
    fn joints_are_continuous_to_the_jerk_and_the_ends_match_the_samples() {
        let w = 2.0;
        let s = sampled(
            |t| {
                [
                    [(w * t).sin(), (w * t).cos(), 0.1 * t],
                    [w * (w * t).cos(), -w * (w * t).sin(), 0.1],
                    [-w * w * (w * t).sin(), -w * w * (w * t).cos(), 0.0],
                    [-w * w * w * (w * t).cos(), w * w * w * (w * t).sin(), 0.0],
                ]
            },
            10.0,
            50.0,
        );
        let p = fit(&s, 6).unwrap();
        assert!(max_error(&p, &s) < 1e-3, "{}", max_error(&p, &s));
        let mut t = p.start;
        for piece in &p.pieces[..p.pieces.len() - 1] {
            t += piece.duration;
            for d in 0..4 {
                let (a, b) = (p.at(t - 1e-9, d), p.at(t + 1e-9, d));
                assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-5), "d = {d} at {t}: {a:?} {b:?}");
            }
        }
        let end = s.last().unwrap();
        assert!((0..3).all(|i| (p.at(end.t, 1)[i] - end.v[i]).abs() < 1e-9));
        assert!(fit(&s[..1], 1).is_none() && fit(&s, 0).is_none());
    }
}
