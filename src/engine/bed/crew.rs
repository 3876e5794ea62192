//! The threads of a bed on several workers: a rayon pool of `workers - 1` threads
//! that the bed owns (never rayon's global pool), worker 0 being the thread that
//! calls. The threads are kept between iterations: a spawn and join of scoped threads
//! per iteration cost ~120 us, a wake-up of a pool thread a few.

use crate::error::{Error, Result};
use std::sync::Mutex;

/// The pool of a bed's helpers 1..k.
pub(super) struct Crew {
    pool: rayon::ThreadPool,
    workers: usize,
}

impl std::fmt::Debug for Crew {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Crew({})", self.workers)
    }
}

impl Crew {
    /// A crew of `workers` (at least 2): the calling thread and `workers - 1` helpers.
    pub(super) fn new(workers: usize) -> Result<Crew> {
        debug_assert!(workers >= 2, "a crew of {workers}");
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(workers - 1)
            .thread_name(|h| format!("cempack-slab-{}", h + 1))
            .build()
            .map_err(|e| Error::invalid("threads", format!("cannot start a worker thread: {e}")))?;
        Ok(Crew { pool, workers })
    }

    /// `f(0)` on the calling thread and `f(w)` for every helper `w`, all at once;
    /// returns when every call has returned (a panic of one of them is resumed then).
    ///
    /// All at once: the slab workers wait for one another, so each call needs a thread
    /// of its own. The pool has one thread per helper call, and a pool thread takes a
    /// call only when it is idle; while a call is still queued, fewer calls than pool
    /// threads are running, so an idle thread takes it.
    pub(super) fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        self.pool.in_place_scope(|s| {
            for w in 1..self.workers {
                s.spawn(move |_| f(w));
            }
            f(0);
        });
    }

    /// `out[k] = f(items[k])` for every `k`, the items in one run of consecutive items
    /// per worker.
    pub(super) fn map_into<T: Send>(
        &self,
        items: &[u32],
        f: impl Fn(usize) -> T + Sync,
        out: &mut Vec<T>,
    ) {
        let k = self.workers;
        let parts: Vec<Mutex<Vec<T>>> = (0..k).map(|_| Mutex::new(Vec::new())).collect();
        self.run(&|w| {
            let part = &items[w * items.len() / k..(w + 1) * items.len() / k];
            let done: Vec<T> = part.iter().map(|&i| f(i as usize)).collect();
            *parts[w].lock().unwrap() = done;
        });
        out.clear();
        for p in parts {
            out.extend(p.into_inner().unwrap());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// The crew runs every call at once (each waits for the others), hands a helper's
    /// panic, with its message, to the caller, and works on after it.
    #[test]
    fn crew_runs_every_worker_at_once_and_reports_a_panic() {
        let crew = Crew::new(3).unwrap();
        for round in 0..200 {
            // Every worker waits for the others: this returns only if all three run at
            // once.
            let arrived = AtomicUsize::new(0);
            let sum = AtomicUsize::new(0);
            crew.run(&|w| {
                arrived.fetch_add(1, Ordering::AcqRel);
                while arrived.load(Ordering::Acquire) < 3 {
                    std::thread::yield_now();
                }
                sum.fetch_add(w + round, Ordering::Relaxed);
            });
            assert_eq!(sum.load(Ordering::Relaxed), 3 + 3 * round);
        }
        let hit = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            crew.run(&|w| assert!(w != 2, "worker 2 fails"));
        }));
        let message = hit.expect_err("a helper's panic reaches the caller");
        assert_eq!(
            message.downcast_ref::<&str>().copied(),
            Some("worker 2 fails")
        );
        // The crew still works after it, and dropping it ends its threads.
        let ran = AtomicUsize::new(0);
        crew.run(&|_| {
            ran.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(ran.load(Ordering::Relaxed), 3);
        drop(crew);
    }

    /// `map_into` maps every item, in order, whatever the split.
    #[test]
    fn map_into_keeps_the_order() {
        let crew = Crew::new(2).unwrap();
        for n in [0usize, 1, 2, 3, 17, 1000] {
            let items: Vec<u32> = (0..n as u32).rev().collect();
            let mut out = Vec::new();
            crew.map_into(&items, |i| i * 3, &mut out);
            assert_eq!(
                out,
                items.iter().map(|&i| i as usize * 3).collect::<Vec<_>>()
            );
        }
    }
}
