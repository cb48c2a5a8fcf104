//! The fluid step allocates nothing: a counting global allocator sees zero allocations across
//! steps of the corner solver (after warm-up steps that let rayon start its threads).
//!
//! The steps run on a one-thread rayon pool so that the count is deterministic: with several
//! threads, rayon's work-stealing deques occasionally grow or shrink their buffers (seen once:
//! 2 allocations in 10 steps on a loaded machine) — rayon's bookkeeping, not the solver's.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn fluid_step_does_not_allocate() {
    let case = capsule_view::case::Case::parse(
        "name = \"a\"\n[physics]\nre = 50.0\n[geometry]\nkind = \"corner\"\ninlet_length = 6.0\noutlet_length = 9.0\n[numerics]\ncells_per_diameter = 8\n[stop]\nt_end = 1.0\n",
        "test",
    )
    .unwrap();
    let mut sim = capsule_view::sim::Simulation::from_case(&case).unwrap();
    for _ in 0..3 {
        sim.fluid.step(0.02);
    }
    // Run inside the pool, as `Simulation::run` does: parallel loops started from outside a
    // worker go through rayon's global injector queue, which allocates a block every 63 jobs
    // (rayon's, not ours).
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let (before, after) = pool.install(|| {
        sim.fluid.step(0.02);
        let before = ALLOCS.load(Ordering::SeqCst);
        for _ in 0..10 {
            sim.fluid.step(0.02);
        }
        (before, ALLOCS.load(Ordering::SeqCst))
    });
    assert_eq!(after - before, 0, "{} allocations in 10 steps", after - before);
}
