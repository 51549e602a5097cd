//! Scoped worker threads, the one pool behind `campaign run`'s workers
//! ([`super::workers::run`]) and `scene sweep`'s compressions ([`super::sweep`]):
//! [`scoped`] runs N workers, each given its index; [`queue`] runs a list of tasks on N
//! workers, each taking the next task when it is free. The results come back in index
//! order, whatever order they finished in, and a worker or a task that panics is reported
//! ([`Panicked`], with the panic's message) rather than taking the caller down with it.
//!
//! Threads are scoped ([`std::thread::scope`]): a worker may borrow from the caller, and
//! every worker has ended when the call returns.

use std::any::Any;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A worker of [`scoped`] or a task of [`queue`] that panicked.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("panicked: {message}")]
pub struct Panicked {
    /// The worker's index ([`scoped`]) or the task's ([`queue`]).
    pub index: usize,
    /// What the panic said (`(no message)` when it carried no text).
    pub message: String,
}

/// The text a caught panic carried (`(no message)` when it carried no text).
pub fn panic_text(payload: &(dyn Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".to_string())
}

/// Run `work(w)` for w in 0..n, each on a thread of its own; the results by w, a worker
/// that panicked as [`Panicked`] (the others run to their end).
pub fn scoped<T, F>(n: usize, work: F) -> Vec<Result<T, Panicked>>
where
    T: Send,
    F: Fn(usize) -> T + Sync,
{
    let work = &work;
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..n).map(|w| s.spawn(move || work(w))).collect();
        handles
            .into_iter()
            .enumerate()
            .map(|(w, h)| {
                h.join().map_err(|payload| Panicked {
                    index: w,
                    message: panic_text(payload.as_ref()),
                })
            })
            .collect()
    })
}

/// Run `task(k)` for k in 0..n_tasks on `workers` threads (at least one, at most one a
/// task), each taking the next k when it is free; the results by k. A task that panics is
/// [`Panicked`] with its index, and its worker goes on with the next task.
pub fn queue<T, F>(workers: usize, n_tasks: usize, task: F) -> Vec<Result<T, Panicked>>
where
    T: Send,
    F: Fn(usize) -> T + Sync,
{
    let next = AtomicUsize::new(0);
    let per_worker = scoped(workers.max(1).min(n_tasks), |_| {
        let mut done = Vec::new();
        loop {
            let k = next.fetch_add(1, Ordering::Relaxed);
            if k >= n_tasks {
                return done;
            }
            let r = catch_unwind(AssertUnwindSafe(|| task(k))).map_err(|payload| Panicked {
                index: k,
                message: panic_text(payload.as_ref()),
            });
            done.push((k, r));
        }
    });
    let mut results: Vec<Option<Result<T, Panicked>>> = (0..n_tasks).map(|_| None).collect();
    for done in per_worker {
        for (k, r) in done.expect("a worker catches its tasks' panics") {
            results[k] = Some(r);
        }
    }
    results
        .into_iter()
        .map(|r| r.expect("every task was taken"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn scoped_workers_get_their_index_and_a_panic_is_reported_in_its_place() {
        let r = scoped(4, |w| {
            if w == 2 {
                panic!("worker two fails");
            }
            w * 10
        });
        assert_eq!(r.len(), 4);
        assert_eq!(r[0], Ok(0));
        assert_eq!(r[1], Ok(10));
        assert_eq!(
            r[2],
            Err(Panicked {
                index: 2,
                message: "worker two fails".into()
            })
        );
        assert_eq!(r[3], Ok(30));
        assert!(scoped(0, |w| w).is_empty());
    }

    #[test]
    fn a_queue_runs_every_task_once_in_index_order_and_survives_a_panicking_task() {
        let seen = Mutex::new(Vec::new());
        let r = queue(3, 20, |k| {
            seen.lock().unwrap().push(k);
            if k == 7 {
                panic!("task {k} fails");
            }
            k * k
        });
        let mut seen = seen.into_inner().unwrap();
        seen.sort();
        assert_eq!(seen, (0..20).collect::<Vec<_>>(), "each task once");
        for (k, x) in r.iter().enumerate() {
            if k == 7 {
                assert_eq!(x.as_ref().unwrap_err().index, 7);
                assert_eq!(x.as_ref().unwrap_err().message, "task 7 fails");
            } else {
                assert_eq!(*x, Ok(k * k));
            }
        }
        // No workers asked for is one; no tasks start no thread.
        assert_eq!(queue(0, 2, |k| k), vec![Ok(0), Ok(1)]);
        assert!(queue(4, 0, |k| k).is_empty());
    }
}
