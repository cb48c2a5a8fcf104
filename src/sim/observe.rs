//! The time loop's side of its outputs: what a run hands over ([`Observer`], [`Wants`],
//! [`MeshFrame`]) and what a checkpoint keeps ([`SimState`]). The sinks (`record`) and the
//! checkpoint files (`checkpoint`) implement and read these; the simulation never imports
//! them, so outputs depend on the simulation and never the other way round.

use crate::diagnostics::{CapsuleScalars, FluidScalars, MidPlane, SliceFields};
use crate::error::Result;

use super::DtLimit;

/// What the sinks of a run take; the time loop assembles nothing else.
#[derive(Clone, Copy, Debug, Default)]
pub struct Wants {
    /// Fluid, capsule and pair scalar series.
    pub scalars: bool,
    /// Mid-plane fields (none: no slice is assembled).
    pub slices: SliceFields,
    /// Membrane vertices with per-vertex σ2.
    pub meshes: bool,
    /// Per-vertex normals with the meshes.
    pub normals: bool,
    /// Each membrane's section by z = 0.
    pub outlines: bool,
}

/// What the time loop hands to its outputs.
pub trait Observer {
    fn wants(&self) -> Wants;
    fn scalars(&mut self, step: u64, t: f64, s: &FluidScalars) -> Result<()>;
    fn slice(&mut self, _step: u64, _t: f64, _plane: &MidPlane) -> Result<()> {
        Ok(())
    }
    /// Per-capsule scalars, the membrane solver series ([`crate::log::names::MEMBRANE_SOLVER_SERIES`]) and
    /// the interspacing (i, d) of each neighbour pair ([`crate::log::names::PAIR_SERIES`]).
    fn capsules(
        &mut self,
        _step: u64,
        _t: f64,
        _s: &[CapsuleScalars],
        _membrane: [f64; 5],
        _pairs: &[crate::diagnostics::PairScalars],
    ) -> Result<()> {
        Ok(())
    }
    /// A capsule has been removed at the outlet.
    fn capsule_removed(&mut self, _step: u64, _t: f64, _id: usize) -> Result<()> {
        Ok(())
    }
    /// One capsule's membrane mesh.
    fn mesh(&mut self, _step: u64, _t: f64, _frame: &MeshFrame<'_>) -> Result<()> {
        Ok(())
    }
    /// The fine window's boxes (physical `[lo, hi]` corners, a), with every mesh output of a
    /// windowed run.
    fn window(&mut self, _step: u64, _t: f64, _boxes: &[[[f64; 3]; 2]]) -> Result<()> {
        Ok(())
    }
    /// The run's state after a whole step whose outputs have all been handed over
    /// (`--checkpoint-every`, the end of a run that checkpoints, an interrupt).
    fn checkpoint(&mut self, _state: &SimStateView<'_>) -> Result<()> {
        Ok(())
    }
}

/// One capsule's membrane at one output time.
pub struct MeshFrame<'a> {
    pub id: usize,
    pub triangles: &'a [[usize; 3]],
    pub positions: &'a [nalgebra::Vector3<f64>],
    /// Per-vertex σ2 (Gs); empty unless [`Wants::meshes`].
    pub sigma2: &'a [f32],
    /// Per-vertex unit outward normals; empty unless [`Wants::normals`].
    pub normals: &'a [nalgebra::Vector3<f64>],
    pub centroid: [f64; 3],
    /// Section by the mid-plane z = 0: segments [x_a, y_a, x_b, y_b] (a); empty unless
    /// [`Wants::outlines`].
    pub outline: &'a [[f64; 4]],
}

/// Everything a run needs to continue bit for bit (checkpoints, [`crate::checkpoint`]). `F` is
/// the fluid part: owned ([`crate::fluid::FluidState`], what a checkpoint reads back) or by
/// reference ([`SimStateView`], what a running simulation hands to [`Observer::checkpoint`]
/// without copying its fields); both encode to the same bytes.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimState<F = crate::fluid::FluidState> {
    pub fluid: F,
    pub capsules: Vec<crate::capsule::CapsuleState>,
    /// Capsules released so far (release protocol).
    pub released: Option<usize>,
    pub exits: Vec<(usize, f64)>,
    pub next_slice: f64,
    pub next_mesh: f64,
    pub next_checkpoint: f64,
    pub dt_limit: DtLimit,
    pub dt_prev: Option<f64>,
    pub max_near_wall: usize,
    pub next_spectrum: f64,
    pub spectrum_every: f64,
}

/// [`SimState`] with the fluid fields by reference.
pub type SimStateView<'a> = SimState<crate::fluid::FluidView<'a>>;

impl<F> SimState<F> {
    /// The same state with the fluid part replaced by `f(fluid)`.
    pub fn map_fluid<G>(self, f: impl FnOnce(F) -> G) -> SimState<G> {
        SimState {
            fluid: f(self.fluid),
            capsules: self.capsules,
            released: self.released,
            exits: self.exits,
            next_slice: self.next_slice,
            next_mesh: self.next_mesh,
            next_checkpoint: self.next_checkpoint,
            dt_limit: self.dt_limit,
            dt_prev: self.dt_prev,
            max_near_wall: self.max_near_wall,
            next_spectrum: self.next_spectrum,
            spectrum_every: self.spectrum_every,
        }
    }
}

impl SimStateView<'_> {
    /// The owned copy.
    pub fn to_state(&self) -> SimState {
        self.clone().map_fluid(|f| f.to_state())
    }
}
