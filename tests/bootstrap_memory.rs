//! The memory of `compare`'s bootstrap (issue 35): `--resamples` at its bound had kept every
//! replicate's findings (kilobytes each) and was killed for memory. The replicates are now
//! reduced as they are drawn to what the judgement reads, so the heap grows per replicate by
//! the few numbers kept for the intervals, not by a replicate's findings.
//!
//! Its own test binary: the heap is counted by a global allocator, which no other test shares.

use spheropod::analysis::bootstrap::{resample, Settings};
use spheropod::analysis::synthetic::study;
use spheropod::sim::SurvivorCriteria;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, counting the bytes held now and the most held since [`reset_peak`].
struct Counting;

static HELD: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = HELD.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        unsafe { System.dealloc(p, layout) };
        HELD.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The most bytes held during `resample` of the study with `resamples` replicates, above what
/// was held before it.
fn peak_of(resamples: usize) -> usize {
    let records = study(2);
    let criteria = SurvivorCriteria::default();
    let before = HELD.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let r = resample(&records, &criteria, Settings { resamples, seed: 5 }, &|| {});
    let peak = PEAK.load(Ordering::Relaxed) - before;
    assert!(r.cells.iter().all(|c| c.survival_interval.is_some_and(|i| i.replicates == resamples)));
    drop(r);
    peak
}

#[test]
fn the_bootstrap_does_not_keep_every_replicate() {
    let (small, large) = (2048, 10 * 2048);
    let (a, b) = (peak_of(small), peak_of(large));
    let per_replicate = b.saturating_sub(a) as f64 / (large - small) as f64;
    eprintln!("peak heap: {a} bytes at {small} replicates, {b} at {large}: {per_replicate:.0} bytes per replicate");
    // Each replicate keeps its 27 cells' two numbers and the values of the findings' numbers
    // (8 bytes each; the vectors' doubling up to twice that); a replicate's findings kept whole
    // had been kilobytes.
    assert!(per_replicate < 2500.0, "{per_replicate:.0} bytes per replicate");
}
