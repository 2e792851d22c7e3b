//! Many designs over all cores: the simulator's lane batches ([`crate::sim::batch`]), spread
//! over rayon's threads.
//!
//! The core crate evaluates one batch on the calling thread and has no thread pool; the
//! commands, the report and the Python package that evaluate many designs at once all do it
//! the same way, through [`in_lane_batches`].

use crate::sim::lane_width;
use rayon::prelude::*;

/// `batch` applied to consecutive chunks of `items`, one lane width long (the last may be
/// shorter), in parallel over rayon's threads; the outputs in the order of `items`.
///
/// `batch` gets a chunk and returns one output per item (or any number: they are
/// concatenated in chunk order). Chunks of the lane width keep every core's SIMD lanes full.
///
/// ```
/// use spheropod::parallel::in_lane_batches;
/// use spheropod::sim::batch::evaluate_batch;
/// use spheropod::{Design, Engine, Scenario};
///
/// let scenario = Scenario::with_steps(1.62, 60.0, 50);
/// let designs = vec![Design::centre(); 11];
/// let losses = in_lane_batches(&designs, |chunk| {
///     let cases: Vec<_> = chunk.iter().map(|d| (*d, scenario)).collect();
///     evaluate_batch(Engine::Lanes, &cases).into_iter().map(|e| e.loss).collect()
/// });
/// assert_eq!(losses.len(), 11);
/// assert!(losses.iter().all(|l| l.to_bits() == losses[0].to_bits()));
/// ```
pub fn in_lane_batches<I, T, F>(items: &[I], batch: F) -> Vec<T>
where
    I: Sync,
    T: Send,
    F: Fn(&[I]) -> Vec<T> + Sync + Send,
{
    items.par_chunks(lane_width().max(1)).flat_map_iter(batch).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_keep_the_order_of_the_items_whatever_the_chunking() {
        let items: Vec<usize> = (0..37).collect();
        let out = in_lane_batches(&items, |chunk| {
            assert!(chunk.len() <= lane_width());
            chunk.iter().map(|k| k * 10).collect()
        });
        assert_eq!(out, (0..37).map(|k| k * 10).collect::<Vec<_>>());
        assert!(in_lane_batches(&[] as &[usize], |c| c.to_vec()).is_empty());
    }
}
