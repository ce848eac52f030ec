//! Independent runs side by side, one worker thread each.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

/// The workers for `threads` (0: all cores), never more than `jobs`.
pub fn workers(threads: usize, jobs: usize) -> usize {
    match threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    }
    .min(jobs.max(1))
}

/// Runs `run` on every job, on `threads` worker threads (0: all cores), each worker
/// taking the next job in the given order as it becomes free (so put the longest
/// first), and returns the results in the jobs' order.
pub fn side_by_side<J: Sync, R: Send>(
    jobs: &[J],
    threads: usize,
    run: impl Fn(&J) -> R + Sync,
) -> Vec<R> {
    let results: Vec<Mutex<Option<R>>> = jobs.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..workers(threads, jobs.len()) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(k) else { break };
                let result = run(job);
                *results[k].lock().unwrap_or_else(PoisonError::into_inner) = Some(result);
            });
        }
    });
    results
        .into_iter()
        .map(|slot| {
            slot.into_inner()
                .unwrap_or_else(PoisonError::into_inner)
                .expect("every job ran")
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn results_come_in_the_jobs_order() {
        let jobs: Vec<u64> = (0..37).collect();
        for threads in [1, 2, 5] {
            let out = super::side_by_side(&jobs, threads, |&k| k * k);
            assert_eq!(out, jobs.iter().map(|k| k * k).collect::<Vec<_>>());
        }
    }
}
