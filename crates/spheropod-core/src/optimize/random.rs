//! Random search in SPEC 9's start distribution: the trial's start first, then fresh draws
//! (`u_0..u_7 ~ U(-1.5, 1.5)`, `u_8..u_10 ~ U(0, 2 pi)`) from the trial's generator, forward
//! passes only, in batches of [`RandomSearch::BATCH`]; the result is the best design drawn.

use crate::optimize::method::{Ask, Method, Tell};
use crate::optimize::problem::Point;
use crate::optimize::start::initial_raw;
use rand_chacha::ChaCha8Rng;

/// Random search.
pub struct RandomSearch {
    start: Option<Point>,
    remaining: usize,
    total: usize,
    rng: ChaCha8Rng,
    best: Option<(f64, Point)>,
    fallback: Point,
}

impl RandomSearch {
    /// Points per ask (one lane batch).
    pub const BATCH: usize = 8;

    /// `points` designs: `start`, then `points - 1` draws from `rng`.
    pub fn new(start: Point, points: usize, rng: ChaCha8Rng) -> Self {
        Self { start: Some(start), remaining: points, total: points, rng, best: None, fallback: start }
    }
}

impl Method for RandomSearch {
    fn ask(&mut self) -> Option<Ask> {
        if self.remaining == 0 {
            return None;
        }
        let n = self.remaining.min(Self::BATCH);
        let mut points = Vec::with_capacity(n);
        for _ in 0..n {
            points.push(match self.start.take() {
                Some(s) => s,
                None => initial_raw(&mut self.rng),
            });
        }
        self.remaining -= n;
        Some(Ask::Losses(points))
    }
    fn tell(&mut self, points: &[Point], told: Tell<'_>) {
        for (i, p) in points.iter().enumerate() {
            let l = told.loss(i);
            if l.is_finite() && self.best.is_none_or(|(b, _)| l < b) {
                self.best = Some((l, *p));
            }
        }
    }
    fn current(&self) -> Point {
        self.best.map_or(self.fallback, |b| b.1)
    }
    fn planned_asks(&self) -> usize {
        self.total.div_ceil(Self::BATCH)
    }
}
