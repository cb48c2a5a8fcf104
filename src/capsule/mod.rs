//! One capsule in the flow: membrane state, forces, node advection, time-step limits, health
//! checks and shape diagnostics. No I/O.
//!
//! # Units (SPEC.md, REFERENCES.md "Conventions")
//! Lengths in a, velocities in U0, time in a/U0, membrane tensions in Gs, nodal forces in Gs·a.
//! The fluid's momentum equation carries the membrane force density as `f_b / Ca`, so nodal
//! forces are spread with the factor `1/Ca` ([`crate::coupling`]). Bending modulus `Eb* = Eb/(Gs
//! a²)`, spontaneous curvature κ0 in 1/a.
//!
//! # Node advection (second order)
//! The nodes move with the interpolated fluid velocity `U^n = Σ w u^n` at their positions X^n,
//! by the variable-step Adams–Bashforth 2 rule (Euler on the first step)
//!
//! ```text
//! X^{n+1} = X^n + Δt [(1 + r/2) U^n − (r/2) U^{n−1}],   r = Δt / Δt_old
//! ```
//!
//! # Explicit membrane time-step limits
//! By default Δt is bounded by the spectral limit of [`spectrum`]: a fraction of `1/Λ`, Λ the
//! largest rate of the linearised membrane with the kernel's blob mobility, estimated at run
//! time. The heuristic below (`numerics.membrane_limit = "heuristic"`) is still computed and
//! logged; measured against the spectrum it is 5–10× too small at 32 cells per diameter and
//! level 4 and too large at 16 and level 4 with the one-ring fit (docs/stability.md §3).
//!
//! Heuristic: a membrane mode of wavelength h relaxes through the viscous fluid at the rate
//! `Gs/(μ h)` (elastic) and `Eb/(μ h³)` (bending). Modes shorter than the grid spacing Δ are not
//! resolved by the kernel (their spread forces cancel over its 4Δ support, and the interpolated
//! velocity cannot vary on that scale), so the shortest mode that moves has
//! `h_eff = max(h_min, Δ)`, h_min the current shortest edge. In the units above
//!
//! ```text
//! Δt_elastic = c_el · Ca · h_eff,     Δt_bending = c_b · Ca · h_eff³ / Eb*
//! ```
//!
//! With the study's current-area force weighting (`capsule.force_area = "current"`) the
//! elastic stiffness of a triangle is J = λ1λ2 times the consistent one, so Δt_elastic is
//! divided by the largest J of the membrane.
//!
//! `c_el`, `c_b` are case parameters (`numerics.membrane_cfl`, default 1); the measured stability
//! edge lies several times higher (docs/validation.md §7).
//!
//! # Health checks
//! Each names the capsule and the node or triangle: non-finite position or velocity, node speed
//! above `max_node_speed`, a degenerate triangle (smaller principal stretch below 0.05 or area
//! below 1e-3 of its reference), a folded edge (adjacent triangle normals more than
//! `max_fold_angle`, default 120°, apart),
//! relative volume drift above `max_volume_drift`.
//!
//! # Volume correction (optional, `numerics.volume_correction`)
//! After each move the nodes are displaced by the minimal-norm step along ∇V that restores V0
//! ([`crate::membrane::volume`]); the cumulative correction is logged so that the uncorrected
//! drift stays visible.
//!
//! # Shape diagnostics
//! Volume second moments `M = ∫ (x − c)(x − c)ᵀ dV` (exact for the polyhedron: per tetrahedron
//! (0, a, b, c), `∫ x xᵀ dV = det/120 (a aᵀ + b bᵀ + c cᵀ + s sᵀ)`, s = a + b + c); the
//! equivalent ellipsoid has semi-axes `sqrt(5 μ_i / V)` for the eigenvalues μ_i of M. The Taylor
//! deformation in the shear plane (y–z, flow along y, gradient along z) is `D = (L − B)/(L + B)`
//! from the 2 × 2 (y, z) block of M.

pub mod mesh_mobility;
pub mod modes;
pub mod spectrum;

use crate::coupling::Stencils;
use crate::diagnostics::CapsuleScalars;
use crate::error::{Error, Result};
use crate::fluid::Fluid;
use crate::membrane::juelicher::Juelicher;
use crate::membrane::volume::correct_volume;
use crate::membrane::{geometry, Bending, Curvatures, Elastic, ForceArea, Helfrich, MembraneLaw, Mesh, TriangleState};
use nalgebra::{Matrix2, Matrix3, Vector3};

/// Mechanical parameters of a capsule.
#[derive(Clone, Debug, PartialEq)]
pub struct CapsuleParams {
    /// Capillary number Ca = μ U0 a / Gs (or μ γ̇ a / Gs in shear).
    pub ca: f64,
    pub law: MembraneLaw,
    /// Eb* = Eb/(Gs a²); 0 = no bending (nothing is computed).
    pub eb: f64,
    /// κ0 in 1/a.
    pub kappa0: f64,
    /// Icosphere level of the mesh.
    pub level: usize,
    /// Curvature stencil of the bending force.
    pub stencil: crate::membrane::bending::Stencil,
    /// Discrete bending operator.
    pub operator: BendingOperator,
    /// Area weighting of the elastic forces: reference (consistent) or current (the study's code).
    pub force_area: ForceArea,
    /// The per-capsule numerics (`[numerics]` of the case).
    pub numerics: CapsuleNumerics,
}

/// The numerical settings of a capsule that the case keeps in `[numerics]`.
#[derive(Clone, Debug, PartialEq)]
pub struct CapsuleNumerics {
    /// Apply the minimal-norm volume correction after every move (reported in
    /// [`CapsuleScalars::volume_correction`]; `numerics.volume_correction`).
    pub volume_correction: bool,
    /// Folded-edge limit: adjacent triangle normals more than this far apart (degrees) stop the
    /// run (`numerics.max_fold_angle`).
    pub max_fold_angle: f64,
    /// β of the mesh-scale mobility ([`mesh_mobility`], `numerics.mesh_mobility`); 0 = off.
    pub mesh_mobility: f64,
}

/// For a membrane alone: no volume correction, the fold limit of 120°, no mesh-scale mobility.
impl Default for CapsuleNumerics {
    fn default() -> Self {
        CapsuleNumerics { volume_correction: false, max_fold_angle: 120.0, mesh_mobility: 0.0 }
    }
}

/// Which discrete bending operator a capsule uses (`capsule.bending_operator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BendingOperator {
    /// Curvatures and Δsκ from local fits ([`crate::membrane::bending`], stencil
    /// `capsule.bending_stencil`): consistent, but blind to mesh-scale undulations.
    #[default]
    Fitted,
    /// The energy-based operator ([`crate::membrane::juelicher`]): the exact gradient of a
    /// discrete Helfrich energy built from dihedral angles, stiff down to the mesh scale; O(Eb)
    /// residual point forces at the 12 valence-5 nodes (docs/validation.md §5).
    Energy,
}

impl BendingOperator {
    /// Its name in a case file.
    pub fn name(self) -> &'static str {
        match self {
            BendingOperator::Fitted => "fitted",
            BendingOperator::Energy => "energy",
        }
    }
}

/// The capsule's bending operator, as `params.operator` chose it, with its workspace.
#[derive(Clone, Debug)]
enum BendingForce {
    /// Local fits ([`Bending`]) with their curvature workspace.
    Fitted(Bending, Curvatures),
    /// The energy operator ([`Juelicher`], which keeps its own workspace).
    Energy(Juelicher),
}

impl BendingForce {
    fn new(p: &CapsuleParams, n: usize) -> Result<BendingForce> {
        let moduli = Helfrich::uniform(p.eb, p.kappa0)?;
        Ok(match p.operator {
            BendingOperator::Fitted => {
                BendingForce::Fitted(Bending::with_moduli(moduli).with_stencil(p.stencil), Curvatures::new(n))
            }
            BendingOperator::Energy => BendingForce::Energy(Juelicher::with_moduli(moduli)),
        })
    }
    /// Nodal bending forces at `x`, overwriting `out` (the fits on rayon threads).
    fn forces(&mut self, mesh: &Mesh, x: &[Vector3<f64>], out: &mut [Vector3<f64>]) -> Result<()> {
        match self {
            BendingForce::Fitted(b, curv) => b.forces_par(mesh, x, curv, out),
            BendingForce::Energy(j) => j.forces(mesh, x, out),
        }
    }
}

/// Which part of the membrane force [`Capsule::forces_at`] evaluates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForcePart {
    /// In-plane elasticity (the surface law, with the capsule's force weighting).
    Elastic,
    /// Bending (the capsule's operator and stencil).
    Bending,
    /// Both.
    Total,
}

impl ForcePart {
    /// Every part, in the order `modes` reports them.
    pub const ALL: [ForcePart; 3] = [ForcePart::Elastic, ForcePart::Bending, ForcePart::Total];
    /// The part of that name ([`ForcePart::name`]).
    pub fn from_name(name: &str) -> Option<ForcePart> {
        ForcePart::ALL.into_iter().find(|p| p.name() == name)
    }
    /// Its name on the command line (`modes --parts`).
    pub fn name(self) -> &'static str {
        match self {
            ForcePart::Elastic => "elastic",
            ForcePart::Bending => "bending",
            ForcePart::Total => "total",
        }
    }
}

/// Limits of the health checks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    pub max_node_speed: f64,
    pub max_volume_drift: f64,
}

/// A capsule: mesh, current positions, forces and the cached coupling stencils.
#[derive(Clone)]
pub struct Capsule {
    pub id: usize,
    pub params: CapsuleParams,
    pub mesh: Mesh,
    /// Current node positions.
    pub x: Vec<Vector3<f64>>,
    /// Interpolated node velocities at the current and the previous step.
    pub vel: Vec<Vector3<f64>>,
    vel_old: Vec<Vector3<f64>>,
    dt_old: Option<f64>,
    /// Total membrane force per node (elastic + bending), Gs·a.
    pub force: Vec<Vector3<f64>>,
    bend_force: Vec<Vector3<f64>>,
    /// Per-triangle state of the last force evaluation.
    pub triangles: Vec<TriangleState>,
    elastic: Elastic,
    bending: BendingForce,
    pub stencils: Stencils,
    pub volume0: f64,
    pub near_wall: usize,
    /// Cumulative volume added by the correction, relative to V0.
    pub corrected: f64,
    /// Wall time of the last force evaluation: [elastic (with the triangle checks), bending], s.
    pub force_seconds: [f64; 2],
    grad: Vec<Vector3<f64>>,
    /// Largest rate Λ of the linearised membrane at the last estimate ([`spectrum`]; 0 before
    /// any), U0/a.
    pub spectral_rate: f64,
    /// The power iteration's vector of the last estimate (its warm start).
    spectral_vector: Vec<Vector3<f64>>,
}

/// What a checkpoint keeps of a capsule: the node positions, the reference (stress-free) state,
/// the velocity history of the AB2 node update, V0 and the cumulative volume correction. The
/// mesh topology, the elastic and bending operators and the stencils are rebuilt from these and
/// the case; forces, curvatures and triangle states are recomputed by the next step before any
/// use.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CapsuleState {
    pub id: usize,
    pub level: usize,
    pub x: Vec<[f64; 3]>,
    pub reference: Vec<[f64; 3]>,
    pub mesh_positions: Vec<[f64; 3]>,
    pub vel: Vec<[f64; 3]>,
    pub vel_old: Vec<[f64; 3]>,
    pub dt_old: Option<f64>,
    pub volume0: f64,
    pub corrected: f64,
    /// The spectral step limit's last rate and power-iteration vector (empty before any).
    pub spectral_rate: f64,
    pub spectral_vector: Vec<[f64; 3]>,
}

fn to_arrays(v: &[Vector3<f64>]) -> Vec<[f64; 3]> {
    v.iter().map(|p| [p.x, p.y, p.z]).collect()
}

fn to_vectors(v: &[[f64; 3]]) -> Vec<Vector3<f64>> {
    v.iter().map(|p| Vector3::new(p[0], p[1], p[2])).collect()
}

/// A failed capsule check or force: the time loop stamps the step and time ([`Error::at`]).
fn unstable(message: String) -> Error {
    Error::Membrane(message)
}

impl Capsule {
    /// A spherical capsule of radius 1 (stress-free) centred at `center`.
    pub fn sphere(id: usize, params: CapsuleParams, center: Vector3<f64>, fluid: &Fluid) -> Result<Capsule> {
        let mut mesh = Mesh::sphere(params.level, 1.0)?;
        mesh.translate(center);
        mesh.set_reference_to_current();
        Capsule::from_mesh(id, params, mesh, fluid)
    }

    /// A capsule on `mesh` (reference state = the mesh's reference positions, current = its
    /// positions).
    pub fn from_mesh(id: usize, params: CapsuleParams, mesh: Mesh, fluid: &Fluid) -> Result<Capsule> {
        let mut c = Capsule::unattached(id, params, mesh)?;
        c.near_wall = c.stencils.update(fluid, &c.x)?;
        Ok(c)
    }

    /// A capsule on `mesh` not yet coupled to a grid (its stencils are empty until a
    /// [`Capsule::from_mesh`] or [`Capsule::transplant`]): for the membrane alone (forces,
    /// spectra, `check`).
    pub fn unattached(id: usize, params: CapsuleParams, mesh: Mesh) -> Result<Capsule> {
        if !(params.ca.is_finite() && params.ca > 0.0) {
            return Err(Error::case("capsule.ca", params.ca, "a finite value > 0"));
        }
        let elastic = Elastic::new(&mesh)?.with_force_area(params.force_area);
        let n = mesh.n_nodes();
        let bending = BendingForce::new(&params, n)?;
        let x = mesh.positions.clone();
        let volume0 = geometry::volume(&mesh, &x)?;
        let c = Capsule {
            id,
            params,
            x,
            vel: vec![Vector3::zeros(); n],
            vel_old: vec![Vector3::zeros(); n],
            dt_old: None,
            force: vec![Vector3::zeros(); n],
            bend_force: vec![Vector3::zeros(); n],
            triangles: vec![TriangleState::default(); mesh.n_triangles()],
            elastic,
            bending,
            stencils: Stencils::new(n),
            volume0,
            near_wall: 0,
            corrected: 0.0,
            force_seconds: [0.0; 2],
            grad: Vec::new(),
            spectral_rate: 0.0,
            spectral_vector: Vec::new(),
            mesh,
        };
        Ok(c)
    }

    /// The state a checkpoint keeps ([`CapsuleState`]).
    pub fn state(&self) -> CapsuleState {
        CapsuleState {
            id: self.id,
            level: self.params.level,
            x: to_arrays(&self.x),
            reference: to_arrays(&self.mesh.reference),
            mesh_positions: to_arrays(&self.mesh.positions),
            vel: to_arrays(&self.vel),
            vel_old: to_arrays(&self.vel_old),
            dt_old: self.dt_old,
            volume0: self.volume0,
            corrected: self.corrected,
            spectral_rate: self.spectral_rate,
            spectral_vector: to_arrays(&self.spectral_vector),
        }
    }

    /// A capsule continued from a saved state, with the case's `params` (same mesh level) in
    /// `fluid` (the stencils are rebuilt at the saved positions, as after the move that
    /// produced them).
    pub fn restore(s: &CapsuleState, params: CapsuleParams, fluid: &Fluid) -> Result<Capsule> {
        if s.level != params.level {
            return Err(Error::case("capsule.mesh_level", params.level, format!("{} (the checkpoint's)", s.level)));
        }
        let mut mesh = Mesh::sphere(params.level, 1.0)?;
        let n = mesh.n_nodes();
        for (what, len) in [
            ("x", s.x.len()),
            ("reference", s.reference.len()),
            ("mesh positions", s.mesh_positions.len()),
            ("vel", s.vel.len()),
            ("vel_old", s.vel_old.len()),
        ] {
            if len != n {
                return Err(Error::Geometry(format!(
                    "checkpoint: capsule {} {what} has {len} nodes, a level-{} mesh {n}",
                    s.id, params.level
                )));
            }
        }
        mesh.positions = to_vectors(&s.mesh_positions);
        mesh.reference = to_vectors(&s.reference);
        let mut c = Capsule::from_mesh(s.id, params, mesh, fluid)?;
        c.x = to_vectors(&s.x);
        c.vel = to_vectors(&s.vel);
        c.vel_old = to_vectors(&s.vel_old);
        c.dt_old = s.dt_old;
        c.volume0 = s.volume0;
        c.corrected = s.corrected;
        c.spectral_rate = s.spectral_rate;
        c.spectral_vector = to_vectors(&s.spectral_vector);
        c.near_wall = c.stencils.update(fluid, &c.x)?;
        Ok(c)
    }

    /// Move the capsule rigidly by `shift` into another scene's `fluid`, as capsule `id`: the
    /// membrane keeps its shape, its reference state and its initial volume V0; the velocity
    /// history restarts (the next step is a first-order one, as after a release).
    pub fn transplant(&mut self, id: usize, shift: Vector3<f64>, fluid: &Fluid) -> Result<()> {
        self.id = id;
        self.x.iter_mut().for_each(|p| *p += shift);
        self.vel.iter_mut().chain(self.vel_old.iter_mut()).for_each(|v| *v = Vector3::zeros());
        self.dt_old = None;
        self.stencils = Stencils::new(self.x.len());
        self.near_wall = self.stencils.update(fluid, &self.x)?;
        Ok(())
    }

    /// Stage: node velocities `U^n` from the fluid (stencils at the current positions).
    pub fn interpolate(&mut self, fluid: &Fluid) -> Result<()> {
        self.stencils.interpolate(fluid, &mut self.vel)
    }

    /// Stage: membrane forces at the current positions (elastic + bending), and the triangle
    /// checks. Errors name the capsule and the triangle.
    pub fn compute_forces(&mut self) -> Result<()> {
        let start = std::time::Instant::now();
        self.elastic.forces_par(&self.params.law, &self.x, &mut self.force, &mut self.triangles)?;
        self.check_triangles()?;
        let elastic = start.elapsed().as_secs_f64();
        self.force_seconds = [elastic, 0.0];
        if self.params.eb > 0.0 {
            self.bending
                .forces(&self.mesh, &self.x, &mut self.bend_force)
                .map_err(|e| unstable(format!("capsule {}: bending failed ({e})", self.id)))?;
            for (f, b) in self.force.iter_mut().zip(&self.bend_force) {
                *f += b;
            }
            self.force_seconds[1] = start.elapsed().as_secs_f64() - elastic;
        }
        Ok(())
    }

    /// Stage: add the velocity of the mesh-scale mobility ([`mesh_mobility`]) of the forces of the
    /// last [`Capsule::compute_forces`] to the interpolated node velocities (nothing with
    /// β = 0). Call once per interpolation.
    pub fn add_mesh_mobility(&mut self) -> Result<()> {
        if self.params.numerics.mesh_mobility == 0.0 {
            return Ok(());
        }
        mesh_mobility::add_mesh_scale_velocity(
            &self.mesh,
            &self.x,
            &self.force,
            self.params.ca,
            self.params.numerics.mesh_mobility,
            &mut self.vel,
        )
        .map_err(|e| unstable(format!("capsule {}: mesh-scale mobility failed ({e})", self.id)))
    }

    /// The membrane force of `part` at arbitrary positions `x` (the capsule's operators and
    /// workspaces; its positions, forces and triangle states are left alone; no checks). For
    /// the linear analysis of [`modes`].
    pub fn forces_at(&mut self, x: &[Vector3<f64>], part: ForcePart, out: &mut [Vector3<f64>]) -> Result<()> {
        out.fill(Vector3::zeros());
        if part != ForcePart::Bending {
            let mut states = vec![TriangleState::default(); self.mesh.n_triangles()];
            self.elastic.forces_par(&self.params.law, x, out, &mut states)?;
        }
        if part != ForcePart::Elastic && self.params.eb > 0.0 {
            let mut bend = vec![Vector3::zeros(); x.len()];
            self.bending.forces(&self.mesh, x, &mut bend)?;
            out.iter_mut().zip(&bend).for_each(|(f, b)| *f += b);
        }
        Ok(())
    }

    /// The per-triangle states (stretches, tensions) at the current positions, refreshed (the
    /// elastic forces are recomputed into [`Capsule::force`]; no checks).
    pub fn refresh_triangles(&mut self) -> Result<&[TriangleState]> {
        self.elastic.forces(&self.params.law, &self.x, &mut self.force, &mut self.triangles)?;
        Ok(&self.triangles)
    }

    /// Stage: add the force density `F/Ca` to the fluid's face forces.
    pub fn spread(&self, force: &mut [Vec<f64>; 3]) -> Result<()> {
        self.stencils.spread(&self.force, 1.0 / self.params.ca, force)
    }

    /// Stage: move the nodes by AB2 over `dt`, then rebuild the stencils (returns the number of
    /// nodes near a wall).
    pub fn advance(&mut self, dt: f64, fluid: &Fluid) -> Result<usize> {
        match self.dt_old {
            None => {
                for (x, u) in self.x.iter_mut().zip(&self.vel) {
                    *x += dt * u;
                }
            }
            Some(d0) => {
                let r = dt / d0;
                let (c1, c0) = (dt * (1.0 + 0.5 * r), -dt * 0.5 * r);
                for ((x, u), uo) in self.x.iter_mut().zip(&self.vel).zip(&self.vel_old) {
                    *x += c1 * u + c0 * uo;
                }
            }
        }
        self.vel_old.copy_from_slice(&self.vel);
        self.dt_old = Some(dt);
        if let Some(i) = self.x.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(unstable(format!("capsule {}: node {i} has a non-finite position", self.id)));
        }
        if self.params.numerics.volume_correction {
            self.grad.resize(self.x.len(), Vector3::zeros());
            let c = correct_volume(&self.mesh, &mut self.x, self.volume0, 1e-12, &mut self.grad)
                .map_err(|e| unstable(format!("capsule {}: {e}", self.id)))?;
            self.corrected += (c.volume_after - c.volume_before) / self.volume0;
        }
        self.near_wall = self.stencils.update(fluid, &self.x)?;
        Ok(self.near_wall)
    }

    /// Explicit membrane limits (Δt_elastic, Δt_bending) on a grid of spacing `grid_h`; bending
    /// is ∞ when Eb* = 0.
    pub fn dt_limits(&self, c_el: f64, c_b: f64, grid_h: f64) -> Result<(f64, f64)> {
        let hmin = geometry::edge_stats(&self.mesh, &self.x)?.min.max(grid_h);
        // the current-area weighting multiplies each triangle's stiffness by its J = λ1λ2
        let stiffening = match self.params.force_area {
            ForceArea::Reference => 1.0,
            ForceArea::Current => self.triangles.iter().map(|s| s.l1 * s.l2).fold(1.0, f64::max),
        };
        let el = c_el * self.params.ca * hmin / stiffening;
        let b = if self.params.eb > 0.0 { c_b * self.params.ca * hmin.powi(3) / self.params.eb } else { f64::INFINITY };
        Ok((el, b))
    }

    /// Node-speed and volume checks after a move.
    pub fn check(&self, limits: &Limits) -> Result<()> {
        for (i, u) in self.vel.iter().enumerate() {
            let s = u.norm();
            if !s.is_finite() || s > limits.max_node_speed {
                return Err(unstable(format!(
                    "capsule {}: node {i} speed {s:.3e} U0 exceeds the limit {} U0 (numerics.max_node_speed)",
                    self.id, limits.max_node_speed
                )));
            }
        }
        let v = geometry::volume(&self.mesh, &self.x)?;
        let drift = (v - self.volume0) / self.volume0;
        if !drift.is_finite() || drift.abs() > limits.max_volume_drift {
            return Err(unstable(format!(
                "capsule {}: volume drift {:+.3e} exceeds ±{} (numerics.max_volume_drift)",
                self.id, drift, limits.max_volume_drift
            )));
        }
        Ok(())
    }

    fn check_triangles(&mut self) -> Result<()> {
        let a0 = self.elastic.reference_areas();
        for (t, s) in self.triangles.iter().enumerate() {
            if !(s.l2 >= 0.05 && s.area >= 1e-3 * a0[t] && s.sigma2.is_finite()) {
                return Err(unstable(format!(
                        "capsule {}: triangle {t} degenerate (λ1 = {:.3e}, λ2 = {:.3e}, area/A0 = {:.3e}; limits λ2 ≥ 0.05, area/A0 ≥ 1e-3)",
                        self.id,
                        s.l1,
                        s.l2,
                        s.area / a0[t]
                    ),
                ));
            }
        }
        let tri = self.mesh.triangles();
        let normal = |t: usize| {
            let [a, b, c] = tri[t];
            (self.x[b] - self.x[a]).cross(&(self.x[c] - self.x[a])).normalize()
        };
        let limit = self.params.numerics.max_fold_angle.to_radians().cos();
        for (e, pair) in self.mesh.edge_triangles().iter().enumerate() {
            let d = normal(pair[0]).dot(&normal(pair[1]));
            if d < limit {
                let ed = self.mesh.edges()[e];
                let mid = 0.5 * (self.x[ed[0]] + self.x[ed[1]]);
                let cen = self.x.iter().sum::<Vector3<f64>>() / self.x.len() as f64;
                let off = mid - cen;
                return Err(unstable(format!(
                        "capsule {}: folded edge {e} (nodes {}–{}) between triangles {} and {}: normals {:.0}° apart (limit {}°, numerics.max_fold_angle), at ({:.3}, {:.3}, {:.3}) a, ({:.3}, {:.3}, {:.3}) a from the node centroid",
                        self.id,
                        ed[0],
                        ed[1],
                        pair[0],
                        pair[1],
                        d.clamp(-1.0, 1.0).acos().to_degrees(),
                        self.params.numerics.max_fold_angle,
                        mid.x,
                        mid.y,
                        mid.z,
                        off.x,
                        off.y,
                        off.z
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Volume centroid, volume and second-moment tensor about the centroid.
    pub fn moments(&self) -> (Vector3<f64>, f64, Matrix3<f64>) {
        let mut vol = 0.0;
        let mut first = Vector3::zeros();
        let mut second = Matrix3::zeros();
        // about a nearby origin (the node mean) for round-off
        let o = geometry::node_mean(&self.x);
        for t in self.mesh.triangles() {
            let (a, b, c) = (self.x[t[0]] - o, self.x[t[1]] - o, self.x[t[2]] - o);
            let det = a.dot(&b.cross(&c));
            vol += det / 6.0;
            first += det / 24.0 * (a + b + c);
            let s = a + b + c;
            second += det / 120.0 * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
        }
        let cen = first / vol;
        let m = second - vol * cen * cen.transpose();
        (cen + o, vol, m)
    }

    /// Shape and motion scalars of the current state (forces must have been computed for σ2).
    pub fn scalars(&self) -> Result<CapsuleScalars> {
        let (cen, vol, m) = self.moments();
        let area = geometry::area(&self.mesh, &self.x)?;
        let sigma2 = geometry::sigma2_stats(&self.triangles);
        let n = self.x.len() as f64;
        let vel: Vector3<f64> = self.vel.iter().sum::<Vector3<f64>>() / n;
        let mut ev: Vec<f64> = m.symmetric_eigenvalues().iter().map(|&l| (5.0 * l.max(0.0) / vol).sqrt()).collect();
        ev.sort_by(|a, b| b.total_cmp(a));
        let yz = Matrix2::new(m[(1, 1)], m[(1, 2)], m[(2, 1)], m[(2, 2)]);
        let e2 = yz.symmetric_eigenvalues();
        let (l, b) = (e2[0].max(e2[1]).max(0.0).sqrt(), e2[0].min(e2[1]).max(0.0).sqrt());
        Ok(CapsuleScalars {
            id: self.id,
            centroid: [cen.x, cen.y, cen.z],
            velocity: [vel.x, vel.y, vel.z],
            speed: vel.norm(),
            area,
            reduced_area: area / (4.0 * std::f64::consts::PI),
            volume: vol,
            volume_drift: (vol - self.volume0) / self.volume0,
            sigma2_max: sigma2.max,
            sigma2_mean: sigma2.area_mean,
            sigma2_mean_tri: sigma2.triangle_mean,
            taylor_d: if l + b > 0.0 { (l - b) / (l + b) } else { 0.0 },
            axes: [ev[0], ev[1], ev[2]],
            near_wall: self.near_wall,
            min_angle: geometry::min_angle(&self.mesh, &self.x)?.to_degrees(),
            min_angle_unstretched: geometry::min_angle_unstretched(&self.mesh, &self.mesh.reference, &self.x)?
                .to_degrees(),
            volume_correction: self.corrected,
            wall_distance: f64::INFINITY,
        })
    }

    /// Per-node σ2 (area-weighted mean of the adjacent triangles), for colouring.
    pub fn node_sigma2(&self, out: &mut Vec<f32>) {
        out.clear();
        out.resize(self.x.len(), 0.0);
        let mut w = vec![0.0f64; self.x.len()];
        let mut acc = vec![0.0f64; self.x.len()];
        for (t, tri) in self.mesh.triangles().iter().enumerate() {
            let s = &self.triangles[t];
            for &i in tri {
                acc[i] += s.area * s.sigma2;
                w[i] += s.area;
            }
        }
        for i in 0..self.x.len() {
            out[i] = if w[i] > 0.0 { (acc[i] / w[i]) as f32 } else { 0.0 };
        }
    }

    /// Elastic energy of the current state (diagnostics).
    pub fn elastic_energy(&self) -> Result<f64> {
        self.elastic.energy(&self.params.law, &self.x)
    }
}
