//! Independent runs (the solves of a grid, the closed loops of a sweep or
//! a table) spread over threads. Each run is a function of its input
//! alone, whichever thread runs it and whatever runs beside it, so the
//! results are those of one thread to the bit; only timings change.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

/// The threads a command uses when it is not told: the cores this process
/// may use.
pub fn available_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `work` applied to every item, on up to `jobs` threads, the items handed
/// out in the order of `items` (put the longest first). `done` sees each
/// result on the calling thread as it arrives (for progress) with its
/// index; the results come back in the order of `items`.
pub fn map<T, R>(items: &[T], jobs: usize, work: impl Fn(&T) -> R + Sync, mut done: impl FnMut(usize, &R)) -> Vec<R>
where
    T: Sync,
    R: Send,
{
    let mut results: Vec<Option<R>> = std::iter::repeat_with(|| None).take(items.len()).collect();
    let next = AtomicUsize::new(0);
    let (sender, receiver) = mpsc::channel::<(usize, R)>();
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, items.len().max(1)) {
            let sender = sender.clone();
            let (next, work) = (&next, &work);
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(i) else { break };
                if sender.send((i, work(item))).is_err() {
                    break;
                }
            });
        }
        drop(sender);
        for (i, r) in receiver {
            done(i, &r);
            results[i] = Some(r);
        }
    });
    results.into_iter().map(|r| r.expect("every item ran (a worker that panicked re-raised the panic)")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_order_whatever_the_jobs() {
        let items: Vec<u64> = (0..50).collect();
        let one = map(&items, 1, |x| x * x, |_, _| {});
        for jobs in [2, 3, 8, 100] {
            let mut seen = 0;
            let many = map(&items, jobs, |x| x * x, |_, _| seen += 1);
            assert_eq!(many, one);
            assert_eq!(seen, items.len());
        }
        assert!(map(&[] as &[u64], 4, |x| *x, |_, _| {}).is_empty());
    }
}
