//! The fast solver's promise: once its workspace and the output have the
//! problem's shape, a solve does not touch the heap.

mod common;

use genu_recruitment::{FastSolver, Recruiter, Solution, Status};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn warm_and_cold_solves_do_not_allocate() {
    let problem = common::model_sized(3);
    let mut next = problem.clone();
    next.r *= 1.02;
    let mut fast = FastSolver::default();
    let mut out = Solution::default();
    fast.solve_into(&problem, &mut out).unwrap();
    assert_eq!(out.status, Status::Solved);
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    fast.solve_into(&next, &mut out).unwrap(); // warm
    fast.reset();
    fast.solve_into(&problem, &mut out).unwrap(); // cold
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(out.status, Status::Solved);
    assert_eq!(
        after - before,
        0,
        "{} heap allocations in two solves",
        after - before
    );
}
