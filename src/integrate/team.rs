//! A team of worker threads for the engine's per-step parallel loops.
//!
//! A step has a handful of short parallel loops (the pair loop's domains, the wall pass), each
//! a few hundred microseconds long at 1e4 particles. A general pool puts its idle workers to sleep between
//! loops, and waking a sleeping thread (a futex and, on a virtual machine, an inter-processor interrupt)
//! costs about as much as the loop; measured here, rayon's pool spent ~13 % of a 2-thread run in the
//! kernel's scheduler. The team's workers instead spin on the count of loops published while the engine is inside
//! a batch of steps ([`Team::spin`]) and park between batches, so no CPU is burnt while the app idles.
//!
//! A loop is `tasks` independent calls `f(0..tasks)`, cut into one block of consecutive tasks per thread,
//! each claimed with one compare-and-swap; the caller works too, and a thread done with its block takes
//! what is left of the others'. Which thread runs a task never changes what the task computes, and results are gathered
//! per task and reduced in task order by the caller, so the engine stays deterministic.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, AtomicUsize, Ordering};
use std::thread::JoinHandle;

/// The job of the current loop: a type-erased `&(dyn Fn(usize) + Sync)` living on the caller's stack.
struct Job<'a> {
    f: &'a (dyn Fn(usize) + Sync),
}

struct Shared {
    /// Per thread (the caller first), its block of the current loop's tasks: one past its last task
    /// (high 32 bits) | its next unclaimed task (low 32 bits); empty once the two meet.
    blocks: Vec<Block>,
    job: AtomicPtr<Job<'static>>,
    done: AtomicUsize,
    /// Set while the engine is inside a batch of steps: workers spin instead of parking.
    active: AtomicBool,
    quit: AtomicBool,
    panicked: AtomicBool,
    /// How many loops have been published. A worker looks at the blocks only once it sees a new one: the
    /// blocks are published one after the other, and a worker that saw the caller's new block before its
    /// own took tasks from the caller's (measured: a quarter of the pair loop's tasks on two threads at
    /// 1e4 spheres, each moving a domain's spheres to the other core and back).
    loops: Block,
}

/// A block's word on a cache line of its own (each thread claims from its own without touching the
/// others' lines; 128 B: the adjacent-line prefetcher fetches lines in pairs).
#[repr(align(128))]
struct Block(AtomicU64);

const INDEX: u64 = u32::MAX as u64;

impl Shared {
    /// Claims and runs tasks of the current loop until none is left; true if it ran any. Thread `me`
    /// takes its own block's tasks from the front, then the other blocks' from the back. A loop's block
    /// of tasks is the same range every time, so that in the engine's loops, whose tasks are fixed ranges
    /// of particles, each thread works on the same particles step after step and finds them in its own
    /// core's caches (on two threads -2 to +7 % against one shared ticket, docs/performance.md); a thread
    /// done early takes over the far end of another's block, the end that thread would reach last.
    fn work(&self, me: usize) -> bool {
        let k = self.blocks.len();
        let mut ran = 0;
        for step in 0..k {
            let own = step == 0;
            let word = &self.blocks[(me + step) % k].0;
            loop {
                let v = word.load(Ordering::Acquire);
                let (end, next) = (v >> 32, v & INDEX);
                if next >= end {
                    break;
                }
                let (claimed, task) = if own { (v + 1, next) } else { (((end - 1) << 32) | next, end - 1) };
                // A claim that lands on the next loop's block (the same word again) is a valid claim
                // of that loop, whose job is then the one published.
                if word.compare_exchange_weak(v, claimed, Ordering::AcqRel, Ordering::Relaxed).is_err() {
                    continue;
                }
                // A claimed task keeps the loop unfinished, so the caller's `Job` is alive and is the one
                // published with this block (it is replaced only after every task is done).
                let job = self.job.load(Ordering::Acquire);
                // SAFETY: see above; the pointer was made from a live `&Job` by `Team::run`.
                let f = unsafe { (*job).f };
                if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(task as usize))).is_err() {
                    self.panicked.store(true, Ordering::Release);
                }
                ran += 1;
            }
        }
        if ran > 0 {
            self.done.fetch_add(ran, Ordering::AcqRel);
        }
        ran > 0
    }
}

/// Runs `f(0..tasks)` on the team, or in order on this thread without one.
pub fn for_each_task(team: Option<&Team>, tasks: usize, f: &(dyn Fn(usize) + Sync)) {
    match team {
        Some(t) => t.run(tasks, f),
        None => (0..tasks).for_each(f),
    }
}

/// A slice that tasks of one parallel loop write in disjoint ranges.
pub struct DisjointMut<T> {
    ptr: *mut T,
    len: usize,
}

// SAFETY: only handed to tasks that touch disjoint ranges (`range`'s contract): moving the handle to
// another thread moves access to its elements, as for a `&mut [T]`.
unsafe impl<T: Send> Send for DisjointMut<T> {}
// SAFETY: tasks on several threads write disjoint ranges (each element moves to one thread: `T: Send`) and
// read shared ones at once (`read`, several threads seeing one element: `T: Sync`).
unsafe impl<T: Send + Sync> Sync for DisjointMut<T> {}

impl<T> DisjointMut<T> {
    pub fn new(v: &mut [T]) -> Self {
        DisjointMut { ptr: v.as_mut_ptr(), len: v.len() }
    }
    /// # Safety
    /// No two live results may overlap, and the slice it came from must outlive them.
    #[allow(clippy::mut_from_ref)]
    #[inline]
    pub unsafe fn range(&self, lo: usize, hi: usize) -> &mut [T] {
        assert!(lo <= hi && hi <= self.len);
        // SAFETY: in bounds (checked); no overlap with another live result (the caller's contract)
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(lo), hi - lo) }
    }

    /// A range to read: several tasks may read the same elements at once.
    ///
    /// # Safety
    /// No live result of [`DisjointMut::range`] may overlap it, and the slice it came from must outlive it.
    #[inline]
    pub unsafe fn read(&self, lo: usize, hi: usize) -> &[T] {
        assert!(lo <= hi && hi <= self.len);
        // SAFETY: in bounds (checked); no one writes it while it lives (the caller's contract)
        unsafe { std::slice::from_raw_parts(self.ptr.add(lo), hi - lo) }
    }
}

/// Worker threads plus the calling thread.
pub struct Team {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    /// Not `Sync`: one caller at a time publishes loops (the blocks hold one loop).
    _one_caller: std::marker::PhantomData<std::cell::Cell<()>>,
}

impl Team {
    /// A team of `threads` in all (the caller and `threads - 1` workers).
    pub fn new(threads: usize) -> Team {
        let shared = Arc::new(Shared {
            blocks: (0..threads.max(1)).map(|_| Block(AtomicU64::new(0))).collect(),
            job: AtomicPtr::new(std::ptr::null_mut()),
            done: AtomicUsize::new(0),
            active: AtomicBool::new(false),
            quit: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
            loops: Block(AtomicU64::new(0)),
        });
        let workers = (1..threads.max(1))
            .map(|k| {
                let s = shared.clone();
                std::thread::Builder::new()
                    .name(format!("vibrobowl-worker-{k}"))
                    .spawn(move || {
                        let mut idle = 0u32;
                        let mut seen = 0;
                        while !s.quit.load(Ordering::Acquire) {
                            let published = s.loops.0.load(Ordering::Acquire);
                            if published != seen && {
                                seen = published;
                                s.work(k)
                            } {
                                idle = 0;
                            } else if s.active.load(Ordering::Acquire) {
                                idle = idle.saturating_add(1);
                                if idle < 1 << 16 {
                                    std::hint::spin_loop();
                                } else {
                                    std::thread::yield_now();
                                }
                            } else {
                                std::thread::park_timeout(std::time::Duration::from_millis(5));
                            }
                        }
                    })
                    .expect("a worker thread")
            })
            .collect();
        Team { shared, workers, _one_caller: std::marker::PhantomData }
    }

    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Keeps the workers spinning (ready for the next loop without a wake-up) until `spin(false)`; the
    /// engine spins them for a batch of steps.
    pub fn spin(&self, on: bool) {
        self.shared.active.store(on, Ordering::Release);
        if on {
            for w in &self.workers {
                w.thread().unpark();
            }
        }
    }

    /// Calls `f(k)` for k in 0..tasks, spread over the team; returns when all are done.
    pub fn run(&self, tasks: usize, f: &(dyn Fn(usize) + Sync)) {
        assert!(((tasks + self.threads()) as u64) < INDEX, "too many tasks for one loop");
        if self.workers.is_empty() || tasks <= 1 {
            (0..tasks).for_each(f);
            return;
        }
        if !self.shared.active.load(Ordering::Acquire) {
            for w in &self.workers {
                w.thread().unpark();
            }
        }
        let job = Job { f };
        self.shared.done.store(0, Ordering::Release);
        // SAFETY (lifetime): the pointer is only followed by a thread holding a claimed task, and this
        // function does not return before every task is done; afterwards no task can be claimed.
        self.shared.job.store(&job as *const Job as *mut Job<'static>, Ordering::Release);
        let k = self.threads();
        for (b, block) in self.shared.blocks.iter().enumerate() {
            let (lo, hi) = (b * tasks / k, (b + 1) * tasks / k);
            block.0.store(((hi as u64) << 32) | lo as u64, Ordering::Release);
        }
        // after every block (Release): a worker that sees the count sees its own block
        self.shared.loops.0.fetch_add(1, Ordering::Release);
        self.shared.work(0);
        while self.shared.done.load(Ordering::Acquire) < tasks {
            std::hint::spin_loop();
        }
        if self.shared.panicked.swap(false, Ordering::AcqRel) {
            panic!("a task of a parallel loop panicked (see the message above)");
        }
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.quit.store(true, Ordering::Release);
        for w in self.workers.drain(..) {
            w.thread().unpark();
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_task_runs_exactly_once_over_many_loops() {
        let team = Team::new(3);
        let hits: Vec<AtomicUsize> = (0..97).map(|_| AtomicUsize::new(0)).collect();
        team.spin(true);
        for _ in 0..500 {
            team.run(hits.len(), &|k| {
                hits[k].fetch_add(1, Ordering::Relaxed);
            });
        }
        team.spin(false);
        // and outside a batch (workers parked, woken by the loop)
        team.run(hits.len(), &|k| {
            hits[k].fetch_add(1, Ordering::Relaxed);
        });
        assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 501));
    }

    #[test]
    #[should_panic(expected = "a task of a parallel loop panicked")]
    fn a_panicking_task_is_reported_to_the_caller() {
        let team = Team::new(2);
        team.run(64, &|k| assert!(k != 40, "task 40"));
    }
}
