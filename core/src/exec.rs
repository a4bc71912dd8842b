//! How independent work items are run, and how long work reports its progress.
//!
//! Core's builders (maps from survey walks, a floor's evaluation) take an [`Executor`] and a
//! [`Progress`] instead of spawning threads or drawing bars themselves: [`Sequential`] runs
//! everywhere, [`Threads`] (feature `std`) uses worker threads, and the command line draws
//! its progress bars behind [`Progress`]. Results never depend on the executor: every item is
//! computed alone and the results keep the input order.

use alloc::vec::Vec;

/// Runs `f` over a slice of independent items.
pub trait Executor: Sync {
    /// `f` applied to every item; the results in the items' order.
    fn map<T: Sync, R: Send>(&self, items: &[T], f: &(dyn Fn(&T) -> R + Sync)) -> Vec<R>;
}

/// One item after another on the calling thread.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sequential;

impl Executor for Sequential {
    fn map<T: Sync, R: Send>(&self, items: &[T], f: &(dyn Fn(&T) -> R + Sync)) -> Vec<R> {
        items.iter().map(f).collect()
    }
}

/// Worker threads (at least one, at most one per item), each taking the next item.
#[cfg(feature = "std")]
#[derive(Debug, Clone, Copy)]
pub struct Threads(pub usize);

#[cfg(feature = "std")]
impl Threads {
    /// One worker per core of this machine.
    pub fn all_cores() -> Threads {
        Threads(std::thread::available_parallelism().map_or(1, |n| n.get()))
    }
}

#[cfg(feature = "std")]
impl Executor for Threads {
    fn map<T: Sync, R: Send>(&self, items: &[T], f: &(dyn Fn(&T) -> R + Sync)) -> Vec<R> {
        use std::sync::Mutex;
        use std::sync::atomic::{AtomicUsize, Ordering};
        let workers = self.0.clamp(1, items.len().max(1));
        if workers == 1 {
            return Sequential.map(items, f);
        }
        let next = AtomicUsize::new(0);
        let out: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
        std::thread::scope(|s| {
            for _ in 0..workers {
                s.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(item) = items.get(i) else { break };
                        let r = f(item);
                        if let Ok(mut o) = out.lock() {
                            o[i] = Some(r);
                        }
                    }
                });
            }
        });
        out.into_inner().unwrap_or_default().into_iter().flatten().collect()
    }
}

/// Progress of long work, in stages of counted items. Every method has an empty default.
pub trait Progress: Sync {
    /// A new stage of `total` items begins (the previous one is over).
    fn stage(&self, _name: &str, _total: u64) {}
    /// The current stage turned out to have `more` items.
    fn extend(&self, _more: u64) {}
    /// One more item of the current stage is done.
    fn advance(&self) {}
    /// The work is over.
    fn finish(&self) {}
}

/// Reports nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;

    #[test]
    fn threads_keep_the_input_order_and_match_sequential() {
        let items: Vec<u64> = (0..257).collect();
        let f = |x: &u64| x * x + 1;
        let seq = Sequential.map(&items, &f);
        assert_eq!(Threads(3).map(&items, &f), seq);
        assert_eq!(Threads(0).map(&items, &f), seq);
        assert_eq!(Threads(4).map(&[] as &[u64], &f), Vec::<u64>::new());
        assert_eq!(seq[256], 256 * 256 + 1);
    }
}
