//! The integration tests, as one test binary: every release test binary links the whole
//! dependency tree with thin LTO (≈ 2 CPU-minutes each here), so the modules share one link.
//! `tests/no_alloc.rs` stays a binary of its own (it installs a counting global allocator).
//!
//! Run one group with a filter, e.g. `cargo test --release --test suite corner_capsule::`.

mod common;

mod capsule;
mod checkpoint;
mod cli;
mod corner;
mod corner_capsule;
mod duct;
mod fuzz_case;
mod membrane_relax;
mod mirror;
mod recording;
mod shear_box;
mod stress;
mod window;
