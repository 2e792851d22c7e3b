//! Many designs over all cores: the simulator's lane batches ([`crate::sim::batch`]), spread
//! over rayon's threads.
//!
//! The core crate evaluates one batch on the calling thread and has no thread pool; the
//! commands, the report and the Python package that evaluate many designs at once all do it
//! the same way, through [`in_lane_batches`].

use crate::sim::lane_width;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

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

/// `batch` applied to consecutive chunks of `items`, `chunk` long (the last may be shorter),
/// in parallel over rayon's threads, until `stop` is set: a chunk that would start after it is
/// skipped, and the result is `None`; otherwise the outputs in the order of `items`, as
/// [`in_lane_batches`] gives them with chunks of the lane width. For a caller that must
/// answer a request to stop (Ctrl-C in Python) within one chunk's work, whatever the whole
/// takes.
pub fn in_chunks_until<I, T, F>(items: &[I], chunk: usize, stop: &AtomicBool, batch: F) -> Option<Vec<T>>
where
    I: Sync,
    T: Send,
    F: Fn(&[I]) -> Vec<T> + Sync + Send,
{
    let outputs: Option<Vec<Vec<T>>> =
        items.par_chunks(chunk.max(1)).map(|c| if stop.load(Ordering::Relaxed) { None } else { Some(batch(c)) }).collect();
    outputs.map(|o| o.into_iter().flatten().collect())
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

    #[test]
    fn chunks_until_a_stop_give_every_output_in_order_or_none() {
        let items: Vec<usize> = (0..37).collect();
        let stop = AtomicBool::new(false);
        for chunk in [1, 3, lane_width(), 64] {
            let out = in_chunks_until(&items, chunk, &stop, |c| {
                assert!(c.len() <= chunk);
                c.iter().map(|k| k * 10).collect()
            });
            assert_eq!(out, Some((0..37).map(|k| k * 10).collect::<Vec<_>>()), "chunks of {chunk}");
        }
        // A stop set by the first chunk: the chunks after it are skipped, and nothing is
        // returned (not a part passed off as the whole).
        let many: Vec<usize> = (0..10_000).collect();
        let ran = std::sync::atomic::AtomicUsize::new(0);
        let out = in_chunks_until(&many, 1, &stop, |c| {
            ran.fetch_add(1, Ordering::Relaxed);
            stop.store(true, Ordering::Relaxed);
            c.to_vec()
        });
        assert_eq!(out, None);
        assert!(ran.load(Ordering::Relaxed) < many.len(), "all {} chunks ran despite the stop", many.len());
        assert_eq!(in_chunks_until(&[] as &[usize], 4, &AtomicBool::new(false), |c| c.to_vec()), Some(vec![]));
    }
}
