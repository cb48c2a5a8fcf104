//! # capsule-view
//!
//! Solver and inspection tool for elastic capsules in microfluidic channels: incompressible
//! Navier–Stokes in a straight periodic square duct, the L-shaped corner duct of the study and a
//! shear box, with capsule membranes coupled by the immersed-boundary method, recorded to Rerun
//! and MCAP.
//!
//! ## Equations (dimensionless: lengths in a, velocities in U0, time in a/U0, p in μU0/a)
//!
//! ```text
//! Re_a (∂u/∂t + ∇·(u u)) = −∇p + Δu + f,     ∇·u = 0,     Re_a = Re/3 = ρU0a/μ
//! ```
//!
//! `f = f_b/Ca` is the membrane force density spread onto the faces by [`coupling`] (the fluid's
//! acceleration hook, [`fluid::Fluid::force`]). In the shear box the units are γ̇a and 1/γ̇ and
//! Re_a = Re_s = ργ̇a²/μ.
//!
//! ## The time step ([`fluid::Fluid::step`])
//! 1. advect (explicit, limited upwind-biased flux form, extrapolated as in SBDF2);
//! 2. assemble the momentum right-hand side (history, advection, −∇pⁿ, body force);
//! 3. implicit viscous solve `(α − Δ)u* = b`, α = Re_a a0/Δt, one multigrid solve per component;
//! 4. project: `−Δψ = −∇·u*`, `u = u* − ∇ψ`, `p += αψ − ∇·u*` (rotational form);
//! 5. hold the flow rate (periodic duct);
//! 6. advance the clock.
//!
//! The time loop ([`sim`]) wraps this in the capsule stages (interpolate → membrane forces →
//! spread → fluid step → move nodes → checks), picks Δt from the advective CFL number and the
//! explicit membrane limits (never from viscosity), checks stability and hands scalars, meshes
//! and slices to the sinks ([`record`]).
//!
//! ## Module map
//! * [`case`] — TOML schema, validation, resolved parameters.
//! * [`fluid`] — MAC grid of fluid cells only ([`fluid::grid`]), multigrid
//!   ([`fluid::multigrid`]), coupled operators ([`fluid::ops`]), the solver.
//! * [`membrane`] — capsule membrane, independent of the grid: icosphere meshes, strain-energy
//!   laws, constant-strain-triangle elastic forces, bending, surface geometry.
//! * [`coupling`] — immersed boundary: kernel, cached stencils, interpolation and spreading (the
//!   only module that sees both the grid and membrane nodes).
//! * [`capsule`] — one capsule in the flow: forces, node advection, Δt limits, health checks,
//!   shape diagnostics.
//! * [`scene`] — duct, corner and shear-box geometries, the exact duct profile, wall surfaces.
//! * [`sim`] — the time loop; [`sim::observe`] is its output interface and checkpointed state.
//! * [`checkpoint`] — the run state in a versioned, checksummed file (resume).
//! * [`diagnostics`] — pure functions of the state (fluid and capsule scalars, the mid-plane
//!   slice).
//! * [`record`] — Rerun and MCAP sinks; the Rerun-only entity paths in [`record::entities`].
//! * [`log`] — the run log (MCAP), its one home: format, series names ([`log::names`]), typed
//!   metadata keys ([`log::meta`]), writer and reader.
//! * [`analysis`] — passage metrics, run summaries, report plots, the study's figures and tables,
//!   steady states.
//! * [`sweep`] — many runs as child processes (bounded concurrency, skip complete ones, resume
//!   interrupted ones from their checkpoints) or a Slurm job array.
//! * [`bench`] — the step benchmark.
//!
//! Dependency rules: `fluid`, `membrane`, `scene` import nothing from `sim` or `record`;
//! `membrane` knows nothing of the grid; `sim` imports neither `record` nor `checkpoint` (they
//! implement and read [`sim::observe`]); `record` reads `diagnostics`, never solver internals,
//! and `analysis` never imports `record`. The full map: docs/architecture.md.

pub mod analysis;
pub mod bench;
pub mod capsule;
pub mod case;
pub mod checkpoint;
pub mod coupling;
pub mod diagnostics;
pub mod error;
pub mod fluid;
pub mod log;
pub mod membrane;
pub mod record;
pub mod scene;
pub mod sim;
pub mod sweep;
