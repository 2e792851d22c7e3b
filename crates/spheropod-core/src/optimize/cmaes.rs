//! CMA-ES with its standard settings (Hansen, "The CMA Evolution Strategy: A Tutorial", 2016,
//! Table 1): population `lambda = 4 + floor(3 ln n)`, `mu = lambda/2` log-weighted parents,
//! cumulative step-size adaptation, rank-one and rank-mu covariance updates, `h_sigma` stall
//! of the rank-one path. Forward passes only; one ask is one generation.
//!
//! The initial covariance is diagonal with a per-coordinate standard deviation (for a trial:
//! 0.3 of SPEC 9's start range, 0.9 for the morphology and 0.6·pi for the phases), the mean
//! is the trial's start. The run ends when the budget has no room for another generation, or
//! when the search has collapsed (`sigma · max sqrt(eig C) < 1e-13`, or the condition number of
//! `C` above 1e14).

use crate::model::design::N_PARAMS;
use crate::optimize::method::{Ask, Method, Tell};
use crate::optimize::problem::Point;
use rand::distr::Distribution;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const N: usize = N_PARAMS;
type Mat = [[f64; N]; N];

/// CMA-ES state.
pub struct Cmaes {
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
    mean: Point,
    sigma: f64,
    c: Mat,
    b: Mat,
    d: Point,
    pc: Point,
    ps: Point,
    generation: usize,
    generations: usize,
    rng: ChaCha8Rng,
    /// The last generation's steps `y_k = B D z_k`.
    ys: Vec<Point>,
    best: Option<(f64, Point)>,
    collapsed: bool,
}

impl Cmaes {
    /// Standard population size for `n = 11`: `4 + floor(3 ln n)` = 11.
    pub(crate) fn default_lambda() -> usize {
        4 + (3.0 * (N as f64).ln()).floor() as usize
    }

    /// CMA-ES from `mean` with per-coordinate initial standard deviations `sd` (`sigma_0 = 1`,
    /// `C_0 = diag(sd²)`), for `generations` generations of the standard population.
    pub fn new(mean: Point, sd: Point, generations: usize, rng: ChaCha8Rng) -> Self {
        let n = N as f64;
        let lambda = Self::default_lambda();
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu).map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln()).collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cc = (4.0 + mu_eff / n) / (n + 4.0 + 2.0 * mu_eff / n);
        let cs = (mu_eff + 2.0) / (n + mu_eff + 5.0);
        let c1 = 2.0 / ((n + 1.3).powi(2) + mu_eff);
        let cmu = (1.0 - c1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((n + 2.0).powi(2) + mu_eff));
        let damps = 1.0 + 2.0 * (((mu_eff - 1.0) / (n + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let chi_n = n.sqrt() * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n * n));
        let mut c = [[0.0; N]; N];
        let mut b = [[0.0; N]; N];
        for j in 0..N {
            c[j][j] = sd[j] * sd[j];
            b[j][j] = 1.0;
        }
        Self {
            lambda,
            mu,
            weights,
            mu_eff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
            mean,
            sigma: 1.0,
            c,
            b,
            d: sd,
            pc: [0.0; N],
            ps: [0.0; N],
            generation: 0,
            generations,
            rng,
            ys: Vec::new(),
            best: None,
            collapsed: false,
        }
    }

    /// Generations that fit `points` evaluations.
    pub fn generations_for(points: usize) -> usize {
        points / Self::default_lambda()
    }

    /// The current step size `sigma`.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
}

impl Method for Cmaes {
    fn ask(&mut self) -> Option<Ask> {
        if self.generation >= self.generations || self.collapsed {
            return None;
        }
        self.ys.clear();
        let mut points = Vec::with_capacity(self.lambda);
        for _ in 0..self.lambda {
            let z: Point = std::array::from_fn(|_| StandardNormal.sample(&mut self.rng));
            let y: Point = std::array::from_fn(|i| (0..N).map(|j| self.b[i][j] * self.d[j] * z[j]).sum());
            points.push(std::array::from_fn(|i| self.mean[i] + self.sigma * y[i]));
            self.ys.push(y);
        }
        Some(Ask::Losses(points))
    }

    fn tell(&mut self, points: &[Point], told: Tell<'_>) {
        let n = N as f64;
        let losses: Vec<f64> = (0..points.len()).map(|i| told.loss(i)).collect();
        for (i, p) in points.iter().enumerate() {
            if losses[i].is_finite() && self.best.is_none_or(|(b, _)| losses[i] < b) {
                self.best = Some((losses[i], *p));
            }
        }
        let key = |l: f64| if l.is_nan() { f64::INFINITY } else { l };
        let mut order: Vec<usize> = (0..points.len()).collect();
        order.sort_by(|&a, &b| key(losses[a]).total_cmp(&key(losses[b])).then(a.cmp(&b)));
        // Weighted mean step y_w and the new mean.
        let mut yw = [0.0; N];
        for (k, &i) in order.iter().take(self.mu).enumerate() {
            for j in 0..N {
                yw[j] += self.weights[k] * self.ys[i][j];
            }
        }
        for j in 0..N {
            self.mean[j] += self.sigma * yw[j];
        }
        // C^{-1/2} y_w = B D^{-1} B^T y_w.
        let bt_y: Point = std::array::from_fn(|i| (0..N).map(|j| self.b[j][i] * yw[j]).sum::<f64>() / self.d[i]);
        let inv_sqrt_y: Point = std::array::from_fn(|i| (0..N).map(|j| self.b[i][j] * bt_y[j]).sum());
        let a_s = (self.cs * (2.0 - self.cs) * self.mu_eff).sqrt();
        for j in 0..N {
            self.ps[j] = (1.0 - self.cs) * self.ps[j] + a_s * inv_sqrt_y[j];
        }
        let ps_norm = self.ps.iter().map(|x| x * x).sum::<f64>().sqrt();
        let g = (self.generation + 1) as f64;
        let hsig = ps_norm / (1.0 - (1.0 - self.cs).powf(2.0 * g)).sqrt() / self.chi_n < 1.4 + 2.0 / (n + 1.0);
        let a_c = (self.cc * (2.0 - self.cc) * self.mu_eff).sqrt();
        for j in 0..N {
            self.pc[j] = (1.0 - self.cc) * self.pc[j] + if hsig { a_c * yw[j] } else { 0.0 };
        }
        let dh = if hsig { 0.0 } else { self.c1 * self.cc * (2.0 - self.cc) };
        let keep = 1.0 - self.c1 - self.cmu + dh;
        for r in 0..N {
            for s in 0..N {
                let mut rank_mu = 0.0;
                for (k, &i) in order.iter().take(self.mu).enumerate() {
                    rank_mu += self.weights[k] * self.ys[i][r] * self.ys[i][s];
                }
                self.c[r][s] = keep * self.c[r][s] + self.c1 * self.pc[r] * self.pc[s] + self.cmu * rank_mu;
            }
        }
        self.sigma *= ((self.cs / self.damps) * (ps_norm / self.chi_n - 1.0)).exp();
        let (eig, vecs) = jacobi_eigen(&self.c);
        let max_eig = eig.iter().cloned().fold(f64::MIN, f64::max);
        let min_eig = eig.iter().cloned().fold(f64::MAX, f64::min);
        // `!(x > 0)` on purpose: a NaN eigenvalue counts as a collapse.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let degenerate = !(min_eig > 0.0);
        if degenerate || max_eig / min_eig > 1e14 || !self.sigma.is_finite() || self.sigma * max_eig.sqrt() < 1e-13 {
            self.collapsed = true;
        } else {
            self.b = vecs;
            self.d = std::array::from_fn(|j| eig[j].sqrt());
        }
        self.generation += 1;
    }

    fn current(&self) -> Point {
        self.best.map_or(self.mean, |b| b.1)
    }

    fn planned_asks(&self) -> usize {
        self.generations
    }
}

/// Eigenvalues and eigenvectors (as columns) of a symmetric matrix, by cyclic Jacobi rotations.
pub(crate) fn jacobi_eigen(m: &Mat) -> (Point, Mat) {
    let mut a = *m;
    for r in 0..N {
        for s in 0..r {
            let v = 0.5 * (a[r][s] + a[s][r]);
            a[r][s] = v;
            a[s][r] = v;
        }
    }
    let mut v = [[0.0; N]; N];
    for (j, row) in v.iter_mut().enumerate() {
        row[j] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..N).flat_map(|r| (0..N).filter(move |&s| s != r).map(move |s| (r, s))).map(|(r, s)| a[r][s] * a[r][s]).sum();
        let diag: f64 = (0..N).map(|r| a[r][r] * a[r][r]).sum();
        if off <= 1e-30 * diag || off == 0.0 {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                if a[p][q] == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..N {
                    let akp = a[k][p];
                    let akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..N {
                    let apk = a[p][k];
                    let aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for row in v.iter_mut() {
                    let vp = row[p];
                    let vq = row[q];
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    (std::array::from_fn(|j| a[j][j]), v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimize::method::{drive, Outcome};
    use crate::optimize::problem::{functions, Cost, FnProblem, Problem};
    use rand::SeedableRng;

    fn run(f: fn(&Point) -> f64, mean: Point, sd: f64, budget: usize, seed: u64) -> (Outcome, usize) {
        let mut problem = FnProblem::new(f, |_: &Point| [0.0; N]);
        let mut m = Cmaes::new(mean, [sd; N], Cmaes::generations_for(budget), ChaCha8Rng::seed_from_u64(seed));
        let mut out = Outcome::default();
        let cost = Cost::measured();
        drive(&mut m, &mut problem, &cost, budget as f64, &mut |_| std::ops::ControlFlow::Continue(()), &mut out).unwrap();
        let calls = problem.calls().forward;
        (out, calls)
    }

    #[test]
    fn eigen_decomposes() {
        let mut m = [[0.0; N]; N];
        for r in 0..N {
            for s in 0..N {
                m[r][s] = 1.0 / (1.0 + r as f64 + s as f64) + if r == s { 2.0 } else { 0.0 };
            }
        }
        let (e, v) = jacobi_eigen(&m);
        for r in 0..N {
            for s in 0..N {
                let back: f64 = (0..N).map(|k| v[r][k] * e[k] * v[s][k]).sum();
                assert!((back - m[r][s]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn standard_settings_for_eleven_dimensions() {
        let m = Cmaes::new([0.0; N], [1.0; N], 1, ChaCha8Rng::seed_from_u64(0));
        assert_eq!((m.lambda, m.mu), (11, 5));
        assert!((m.mu_eff - 3.414).abs() < 2e-3, "{}", m.mu_eff);
    }

    /// Hansen's tutorial: about 1500 evaluations reach 1e-8 on the 10-D sphere from sigma 0.5.
    #[test]
    fn reaches_1e_minus_8_on_the_11_d_sphere() {
        for seed in 0..3 {
            let (out, calls) = run(functions::sphere, [1.0; N], 0.5, 20_000, seed);
            let best = out.best.unwrap().0;
            assert!(best < 1e-8, "seed {seed}: {best}");
            let hit = out.curve.iter().find(|(_, l)| *l < 1e-8).unwrap().0;
            assert!(hit < 3000.0, "seed {seed}: reached 1e-8 after {hit} evaluations");
            assert_eq!(calls as f64, out.calls.fpe(&Cost::measured()));
        }
    }

    /// The 11-D Rosenbrock function from the origin: a few thousand evaluations to 1e-8.
    #[test]
    fn reaches_1e_minus_8_on_the_11_d_rosenbrock() {
        for seed in 0..3 {
            let (out, _) = run(functions::rosenbrock, [0.0; N], 0.5, 60_000, seed);
            let best = out.best.unwrap().0;
            assert!(best < 1e-8, "seed {seed}: {best}");
            let hit = out.curve.iter().find(|(_, l)| *l < 1e-8).unwrap().0;
            assert!(hit < 20_000.0, "seed {seed}: reached 1e-8 after {hit} evaluations");
        }
    }
}
