//! The global concurrency limit: at most `max_concurrent` completions run at once (each
//! on a blocking thread) and at most `queue` more wait; any request beyond that is
//! refused at once instead of piling up.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use tokio::sync::{OwnedSemaphorePermit, Semaphore};

/// Admission control shared by HTTP and gRPC.
#[derive(Debug)]
pub struct Limiter {
    permits: Arc<Semaphore>,
    admitted: Arc<AtomicUsize>,
    max_concurrent: usize,
    capacity: usize,
}

/// A request's place in the server (running or waiting); released on drop.
#[derive(Debug)]
pub struct Admission {
    admitted: Arc<AtomicUsize>,
    permits: Arc<Semaphore>,
}

impl Drop for Admission {
    fn drop(&mut self) {
        self.admitted.fetch_sub(1, Ordering::AcqRel);
    }
}

impl Admission {
    /// Waits for a running slot (cancel-safe: dropping the future gives up the wait).
    pub async fn slot(&self) -> OwnedSemaphorePermit {
        self.permits
            .clone()
            .acquire_owned()
            .await
            .expect("the limiter's semaphore is never closed")
    }

    /// A running slot if one is free now and nobody waits for one (a waiting request
    /// gets the next free slot first: this never jumps the queue).
    pub fn try_slot(&self) -> Option<OwnedSemaphorePermit> {
        self.permits.clone().try_acquire_owned().ok()
    }
}

impl Limiter {
    /// A limiter running `max_concurrent` (≥ 1) at once with `queue` waiting.
    pub fn new(max_concurrent: usize, queue: usize) -> Self {
        let max_concurrent = max_concurrent.max(1);
        Limiter {
            permits: Arc::new(Semaphore::new(max_concurrent)),
            admitted: Arc::new(AtomicUsize::new(0)),
            max_concurrent,
            capacity: max_concurrent.saturating_add(queue),
        }
    }

    /// Admits a request, or `None` when `max_concurrent + queue` are already in.
    pub fn try_admit(&self) -> Option<Admission> {
        let mut n = self.admitted.load(Ordering::Acquire);
        loop {
            if n >= self.capacity {
                return None;
            }
            match self
                .admitted
                .compare_exchange_weak(n, n + 1, Ordering::AcqRel, Ordering::Acquire)
            {
                Ok(_) => {
                    return Some(Admission {
                        admitted: self.admitted.clone(),
                        permits: self.permits.clone(),
                    });
                }
                Err(cur) => n = cur,
            }
        }
    }

    /// Completions running now (holding a slot).
    pub fn running(&self) -> usize {
        self.max_concurrent - self.permits.available_permits()
    }

    /// Requests admitted (running, waiting, or streaming frames).
    pub fn admitted(&self) -> usize {
        self.admitted.load(Ordering::Acquire)
    }

    /// Requests admitted but not running.
    pub fn waiting(&self) -> usize {
        self.admitted().saturating_sub(self.running())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn admits_up_to_capacity_and_releases() {
        let l = Limiter::new(1, 1);
        let a = l.try_admit().unwrap();
        let b = l.try_admit().unwrap();
        assert!(l.try_admit().is_none());
        let slot = a.slot().await;
        assert_eq!((l.running(), l.admitted(), l.waiting()), (1, 2, 1));
        // b waits for the slot until a's is released.
        let waiting = tokio::time::timeout(std::time::Duration::from_millis(50), b.slot()).await;
        assert!(waiting.is_err());
        drop(slot);
        drop(a);
        let s2 = b.slot().await;
        assert_eq!(l.running(), 1);
        assert!(l.try_admit().is_some());
        drop(s2);
        drop(b);
        assert_eq!((l.running(), l.admitted()), (0, 0));
    }

    #[tokio::test]
    async fn try_slot_takes_a_free_slot_but_never_jumps_the_queue() {
        let l = Limiter::new(1, 2);
        let (a, b, c) = (
            l.try_admit().unwrap(),
            l.try_admit().unwrap(),
            l.try_admit().unwrap(),
        );
        let held = a.try_slot().expect("a free slot");
        assert!(b.try_slot().is_none(), "the only slot is taken");
        // c queues for the slot; when it is released, c gets it, not a try_slot.
        let waiter = tokio::spawn(async move {
            let s = c.slot().await;
            drop(s);
            c
        });
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        drop(held);
        assert!(b.try_slot().is_none() || waiter.is_finished());
        let _c = waiter.await.unwrap();
        assert!(b.try_slot().is_some(), "free again once c is done");
    }
}
