//! What to simulate: the TOML case schema, its validation, and the resolved solver parameters.
//!
//! Every section rejects unknown fields. Validation names the field, the value and the allowed
//! range, and runs before anything is allocated. Dimensionless groups (SPEC.md): the user gives
//! the channel Reynolds number `Re = ρ U0 W/μ`; the solver uses `Re_a = Re/3` (W = 3a).
//! Resolution is given as cells per capsule diameter `2a`; cells across the duct are 1.5 × that.

mod describe;

use crate::error::{Error, Result};
use crate::fluid::grid::Geometry;
use crate::scene::{self, W};
use serde::Deserialize;
use std::path::Path;

/// A whole case file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Short name; recordings default to `recordings/<name>.rrd`.
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub physics: Physics,
    pub geometry: GeometrySpec,
    #[serde(default)]
    pub numerics: Numerics,
    #[serde(default)]
    pub solver: Solver,
    #[serde(default)]
    pub output: Output,
    pub stop: Stop,
    /// The capsules' mechanics (optional; none = fluid only). Without `[release]` one capsule
    /// starts at `capsule.position`.
    pub capsule: Option<CapsuleSpec>,
    /// Corner scene: capsules released one after another on the primary arm's axis.
    pub release: Option<ReleaseSpec>,
}

/// The study's release protocol (SPEC.md "Several capsules"): spherical capsules released with
/// their centroid on the primary arm's axis (x = z = 0) at `distance` Dc upstream of the corner
/// entrance (y = −W/2 − Dc); the next one as soon as the previous centroid has moved
/// 2(1 + d0) from the release point; each removed when its leading node comes within one initial
/// diameter (2a) of the outlet plane. The run ends once the last one has been removed (or at
/// `stop.t_end`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReleaseSpec {
    /// Dc in a, from the corner entrance y = −W/2 to the release centroid. The study: 30.
    pub distance: f64,
    /// Number of capsules (1 = single, 2 = pair, 10 = train).
    #[serde(default = "default_count")]
    pub count: usize,
    /// d0: the gap parameter of the protocol (release when the previous centroid has moved
    /// 2(1 + d0)); required when count > 1.
    pub spacing: Option<f64>,
    /// Pre-relaxed release (single capsule): run a periodic straight duct with the capsule for
    /// this long (a/U0) first, then insert its shape and the flow around it at the release point.
    pub prerelax: Option<f64>,
    /// Periodic length (a) of that duct; the flow is copied over this length around the capsule.
    #[serde(default = "default_prerelax_length")]
    pub prerelax_length: f64,
}

fn default_prerelax_length() -> f64 {
    12.0
}

fn default_count() -> usize {
    1
}

/// Smallest distance (a) between the inlet plane and a release centroid: one duct width, over
/// which a capsule's disturbance of the inflow decays (docs/results.md, inlet check).
pub const RELEASE_INLET_CLEARANCE: f64 = W;

/// Membrane law of a capsule.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum LawKind {
    #[default]
    NeoHookean,
    Skalak,
}

/// A capsule: an initially spherical, stress-free membrane of radius a.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapsuleSpec {
    /// Capillary number on the shear modulus, Ca = μ U0 a / Gs (shear box: μ γ̇ a / Gs). The
    /// shear-flow literature's Ca_E = μ γ̇ a / Es with Es = 3 Gs is ca / 3.
    pub ca: f64,
    #[serde(default)]
    pub law: LawKind,
    /// Skalak area-dilatation parameter C (law = "skalak" only).
    pub skalak_c: Option<f64>,
    /// Reduced bending modulus Eb/(Gs a²); 0 = no bending. The study: 0.015.
    #[serde(default)]
    pub bending: f64,
    /// Spontaneous curvature κ0 in 1/a (κ = +1/a on the sphere). The study: −2.09.
    #[serde(default)]
    pub kappa0: f64,
    /// Icosphere level of the membrane mesh: 2..=5 = 162, 642, 2562, 10242 nodes.
    #[serde(default = "default_mesh_level")]
    pub mesh_level: usize,
    /// Curvature stencil of the bending force: "two-ring" (quartic fit, default) or
    /// "one-ring" (the study's paraboloid), docs/validation.md §5.
    #[serde(default)]
    pub bending_stencil: crate::membrane::bending::Stencil,
    /// Bending operator: "fitted" (default; curvature fits with `bending_stencil`) or "energy"
    /// (the energy-based Jülicher-type operator, stiff at the mesh scale).
    #[serde(default)]
    pub bending_operator: crate::capsule::BendingOperator,
    /// Area that weights the elastic nodal forces: "reference" (default; the consistent model,
    /// f = −∂E/∂x) or "current" (the corner study's code: each triangle's forces times its
    /// J = λ1λ2, a membrane that stiffens where its area grows; `membrane::elastic`).
    #[serde(default)]
    pub force_area: crate::membrane::ForceArea,
    /// Centre of the sphere at release, in a (duct and shear scenes; the corner scene releases
    /// capsules by `[release]`).
    pub position: Option<[f64; 3]>,
}

fn default_mesh_level() -> usize {
    3
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Channel Reynolds number ρ U0 W / μ.
    pub re: f64,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum GeometryKind {
    Duct,
    Corner,
    /// Simple shear between two walls moving along ±y at z = ±gap/2, periodic in y, free-slip
    /// planes at x = ±width/2. Units there: velocity γ̇a, time 1/γ̇; `physics.re` is
    /// Re_s = ρ γ̇ a²/μ and `capsule.ca` is μ γ̇ a / Gs.
    Shear,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometrySpec {
    pub kind: GeometryKind,
    /// Duct: periodic length along the axis, in a.
    pub length: Option<f64>,
    /// Corner: primary arm from the inlet plane to the corner entrance, in a.
    pub inlet_length: Option<f64>,
    /// Corner: secondary arm from the corner exit to the outlet plane, in a.
    pub outlet_length: Option<f64>,
    /// Shear: wall-to-wall distance (z), in a.
    pub gap: Option<f64>,
    /// Shear: distance between the free-slip planes (x), in a.
    pub width: Option<f64>,
    /// Duct and corner: solve the upper half z > 0 only, with a mirror plane at z = 0 (the
    /// capsules must be centred on it; their membranes stay whole). Half the fluid cost.
    #[serde(default)]
    pub mirror_z: bool,
}

/// How the flow starts.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Initial {
    /// Fluid at rest (the duct is then driven to its flow rate at once).
    Rest,
    /// The developed duct profile in every straight arm, projected (default).
    #[default]
    Developed,
    /// The steady flow of the empty domain (the base flow of [`Window`], computed first by
    /// running the case without capsules to `window.base_tol`): the capsules are released
    /// into a flow that no longer changes. Required with `numerics.window`.
    Steady,
}

/// `[numerics.window]`: solve only the cells near the capsules and hold the rest at the
/// steady flow without capsules ([`crate::fluid::window`]).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Window {
    /// Distance (a) from each capsule's bounding box to its box's edge, before rounding out
    /// to whole coarsest-level cells.
    pub margin: f64,
    /// The base flow is steady when max|∂u/∂t| < base_tol (U0²/a).
    pub base_tol: f64,
    /// Compute the base flow on this coarser grid (cells per diameter; the case's divided by
    /// 2 or 3) and interpolate it to the case's grid ([`crate::fluid::Fluid::prolong_from`]):
    /// the held cells then carry the coarse grid's discretisation error, and a fine base flow
    /// that would take hours is not needed. `None`: the case's own grid.
    pub base_cells_per_diameter: Option<u32>,
}

impl Default for Window {
    fn default() -> Self {
        Window { margin: 5.0, base_tol: 1e-5, base_cells_per_diameter: None }
    }
}

/// Which fluid solves run conjugate gradients preconditioned by one V-cycle
/// (`solver.krylov`; [`crate::fluid::multigrid::Multigrid::set_krylov`]).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Krylov {
    /// Plain V-cycles everywhere.
    Off,
    /// The pressure solve only.
    Pressure,
    /// The pressure and the viscous solves that run V-cycles (low Re): the default.
    #[default]
    All,
}

impl Krylov {
    /// The setting whose case-file name is `name` (`"off"`, `"pressure"`, `"all"`).
    pub fn from_name(name: &str) -> Option<Krylov> {
        [Krylov::Off, Krylov::Pressure, Krylov::All].into_iter().find(|k| k.name() == name)
    }

    pub fn name(self) -> &'static str {
        match self {
            Krylov::Off => "off",
            Krylov::Pressure => "pressure",
            Krylov::All => "all",
        }
    }
}

/// Which explicit membrane limit bounds Δt (`numerics.membrane_limit`).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum MembraneLimit {
    /// `spectral_cfl / Λ` from the linearised membrane ([`crate::capsule::spectrum`]).
    #[default]
    Spectral,
    /// `c_el Ca h_eff` and `c_b Ca h_eff³/Eb*` (`membrane_cfl`).
    Heuristic,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Numerics {
    pub cells_per_diameter: u32,
    /// Advective CFL number: Δt = cfl · h / max(|u| + |v| + |w|).
    pub cfl: f64,
    /// Upper bound on Δt (a/U0).
    pub dt_max: f64,
    /// max|∇·u| after each projection, in units of U0/h.
    pub div_tol: f64,
    /// Tolerance of the implicit viscous solves on the velocity (U0): max residual ≤
    /// visc_tol · (α + 6/h²) ([`crate::fluid::Fluid`]).
    pub visc_tol: f64,
    pub max_cycles: u32,
    pub initial: Initial,
    /// Explicit membrane limits [c_el, c_b]: Δt ≤ c_el·Ca·h_eff and Δt ≤ c_b·Ca·h_eff³/Eb*
    /// (h_eff = max(shortest membrane edge, grid spacing)).
    pub membrane_cfl: [f64; 2],
    /// Which explicit membrane limit bounds Δt: "spectral" (default: `spectral_cfl / Λ`, Λ the
    /// largest rate of the linearised membrane with the kernel's blob mobility, re-estimated
    /// every `spectral_interval`; [`crate::capsule::spectrum`]) or "heuristic" (the
    /// `membrane_cfl` formulas).
    pub membrane_limit: MembraneLimit,
    /// Fraction of the explicit AB2 limit 1/Λ that Δt may take (spectral limit).
    pub spectral_cfl: f64,
    /// Simulated time between two estimates of Λ (a/U0); doubled, up to 8×, while the limit
    /// moves by less than 10 % between estimates.
    pub spectral_interval: f64,
    /// Node speed (U0) above which a capsule run is declared unstable.
    pub max_node_speed: f64,
    /// Relative volume drift |V − V0|/V0 above which a capsule run is declared unstable.
    pub max_volume_drift: f64,
    /// Folded-edge limit (degrees): adjacent membrane triangles whose normals differ by more
    /// stop the run as unstable.
    pub max_fold_angle: f64,
    /// Stop the run when a node's kernel crosses a wall (else it is counted and logged).
    pub stop_on_wall_contact: bool,
    /// Restore each capsule's volume after every move (minimal-norm correction, logged as
    /// `capsule/<id>/volume_correction`). Off by default.
    pub volume_correction: bool,
    /// β of the mesh-scale mobility ([`crate::capsule::mesh_mobility`]): node velocities gain
    /// `β (I − n nᵀ)(F − a f̄)/(6π Ca √a)` for the part of the membrane force the kernel cannot
    /// carry. Default 0.3 (docs/stability.md §8); 0 = off (the plain IB node velocity).
    pub mesh_mobility: f64,
    /// The fine window ([`Window`]); `None`: every cell is solved for.
    pub window: Option<Window>,
}

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            // 16 cells per diameter = 24 across the duct: fast previews, 0.2% duct error
            cells_per_diameter: 16,
            // 0.4 keeps SBDF2 with upwind-biased advection well inside its stability region
            cfl: 0.4,
            dt_max: 0.1,
            div_tol: 1e-6,
            visc_tol: 1e-4,
            max_cycles: 50,
            initial: Initial::Developed,
            membrane_cfl: [1.0, 1.0],
            membrane_limit: MembraneLimit::Spectral,
            // half the AB2 edge: the estimate is checked against measured edges within 20 %
            // (docs/stability.md §3), and the rate grows between estimates as stress builds
            spectral_cfl: 0.5,
            spectral_interval: 1.0,
            max_node_speed: 20.0,
            max_volume_drift: 0.05,
            max_fold_angle: 120.0,
            stop_on_wall_contact: false,
            volume_correction: false,
            // holds the mesh from β = 0.1 on; passage metrics agree within 0.1 % over
            // β = 0.1–1; 0.3 leaves Δt at the CFL step at 32/L4 for Ca ≥ 0.15 (stability.md §8)
            mesh_mobility: 0.3,
            window: None,
        }
    }
}

/// How the fluid's linear systems are solved (`[solver]`): what changes the answer only at the
/// solvers' tolerances (`numerics.div_tol`, `numerics.visc_tol`). Not part of a checkpoint's
/// fingerprint: a run may resume with other solver settings.
#[derive(Clone, Debug, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Solver {
    /// Which solves run conjugate gradients preconditioned by one V-cycle ([`Krylov`]).
    pub krylov: Krylov,
    /// Local relaxation in the Krylov solves' preconditioner: red–black sweeps before and after
    /// its V-cycle where the residual is large (0–16; 0: none; needs `krylov`). Unset:
    /// [`DEFAULT_LOCAL_SWEEPS`] with `krylov`, none without.
    pub local_sweeps: Option<u32>,
}

/// Local sweeps of the Krylov solves when the case does not set `solver.local_sweeps`: with 2 a
/// 32/L4 passage window needed 3 pressure iterations a step, with 4 it needs 2, and 8 gained
/// nothing more (docs/performance.md, issue 41, item 4).
pub const DEFAULT_LOCAL_SWEEPS: u32 = 4;

impl Solver {
    /// Local red–black sweeps of the Krylov solves' preconditioner (0 when `krylov` is off).
    pub fn local_sweeps(&self) -> u32 {
        match (self.krylov, self.local_sweeps) {
            (Krylov::Off, _) => 0,
            (_, Some(n)) => n,
            (_, None) => DEFAULT_LOCAL_SWEEPS,
        }
    }

    /// Whether the pressure solve runs conjugate gradients ([`Krylov`]).
    pub fn krylov_pressure(&self) -> bool {
        self.krylov != Krylov::Off
    }

    /// Whether the V-cycle viscous solves run conjugate gradients ([`Krylov`]).
    pub fn krylov_viscous(&self) -> bool {
        self.krylov == Krylov::All
    }
}

/// A field of the mid-plane slice.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SliceField {
    /// |u|, U0.
    Speed,
    /// p, μU0/a.
    Pressure,
    /// ω_z = ∂v/∂x − ∂u/∂y, U0/a.
    Vorticity,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Scalars every this many steps.
    pub scalars_every: u64,
    /// Mid-plane slice every this much simulated time (0 = never).
    pub slice_interval: f64,
    /// Fields of the mid-plane slice (each its own image).
    pub slice_fields: Vec<SliceField>,
    /// Spacing of the in-plane velocity arrows on the slice, a (0 = none).
    pub slice_arrows: f64,
    /// Colour range of the speed slice, in U0.
    pub speed_range: [f64; 2],
    /// Colour range of the pressure slice, μU0/a (default: the first slice's range).
    pub pressure_range: Option<[f64; 2]>,
    /// Colour range of the vorticity slice, U0/a (default: ± the first slice's max |ω_z|).
    pub vorticity_range: Option<[f64; 2]>,
    /// Log the duct walls.
    pub walls: bool,
    /// Capsule meshes every this much simulated time (0 = never).
    pub mesh_interval: f64,
    /// Per-vertex normals with each mesh frame (smooth shading).
    pub mesh_normals: bool,
    /// Colour range of σ2 on the meshes, in Gs (default [0, 8 Ca]).
    pub sigma2_range: Option<[f64; 2]>,
}

impl Default for Output {
    fn default() -> Self {
        // the duct centreline speed is 2.096 U0: [0, 2.2] keeps one fixed scale for all scenes
        Output {
            scalars_every: 1,
            slice_interval: 0.5,
            slice_fields: vec![SliceField::Speed],
            slice_arrows: 0.5,
            speed_range: [0.0, 2.2],
            pressure_range: None,
            vorticity_range: None,
            walls: true,
            mesh_interval: 0.25,
            mesh_normals: true,
            sigma2_range: None,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stop {
    /// End time in a/U0.
    pub t_end: f64,
    #[serde(default = "default_max_steps")]
    pub max_steps: u64,
    /// Stop early once max|∂u/∂t| falls below this (a steady state).
    pub steady_tol: Option<f64>,
    /// Speed (in U0) above which the run is declared unstable.
    #[serde(default = "default_max_speed")]
    pub max_speed: f64,
}

fn default_max_steps() -> u64 {
    10_000_000
}
fn default_max_speed() -> f64 {
    50.0
}

impl CapsuleSpec {
    fn validate(&self, case: &Case) -> Result<()> {
        range("capsule.ca", self.ca, 0.0, false, 100.0, "0 < ca ≤ 100 (μU0a/Gs)")?;
        match (self.law, self.skalak_c) {
            (LawKind::Skalak, None) => {
                return Err(Error::case("capsule.skalak_c", "missing", "required for law = \"skalak\": C > 0"))
            }
            (LawKind::Skalak, Some(c)) => range("capsule.skalak_c", c, 0.0, false, 1e4, "0 < C ≤ 1e4")?,
            (LawKind::NeoHookean, Some(c)) => {
                return Err(Error::case("capsule.skalak_c", c, "only for law = \"skalak\""));
            }
            _ => {}
        }
        range("capsule.bending", self.bending, 0.0, true, 10.0, "0 ≤ bending ≤ 10 (Eb/(Gs a²))")?;
        range("capsule.kappa0", self.kappa0, -100.0, true, 100.0, "−100 ≤ kappa0 ≤ 100 (1/a)")?;
        if !(2..=5).contains(&self.mesh_level) {
            return Err(Error::case("capsule.mesh_level", self.mesh_level, "2..=5 (162, 642, 2562, 10242 nodes)"));
        }
        let p = match (self.position, &case.release) {
            (Some(_), Some(_)) => {
                return Err(Error::case(
                    "capsule.position",
                    "given",
                    "not with a [release] section (capsules are released on the primary arm's axis)",
                ))
            }
            (None, None) => {
                return Err(Error::case(
                    "capsule.position",
                    "missing",
                    "required without a [release] section: [x, y, z] in a",
                ))
            }
            (Some(p), None) => p,
            (None, Some(r)) => r.centre(),
        };
        for (k, v) in p.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::case(&format!("capsule.position[{k}]"), v, "finite (a)"));
            }
        }
        if case.geometry.mirror_z && p[2] != 0.0 {
            return Err(Error::case(
                "capsule.position[2]",
                p[2],
                "0 with geometry.mirror_z (the capsule must be centred on the mirror plane z = 0)",
            ));
        }
        // the whole sphere plus the kernel's 2 cells must lie in the fluid
        let geo = case.geometry();
        let clear = 1.0 + 2.0 * geo.h;
        let inside = |p: [f64; 3]| {
            let i = ((p[0] - geo.origin[0]) / geo.h).floor() as i32;
            let j = ((p[1] - geo.origin[1]) / geo.h).floor() as i32;
            let k = (p[2] - geo.origin[2]) / geo.h;
            // on a half grid the fluid extends to its mirror image below z = 0
            let k_lo = if geo.mirror_z { -(geo.nz as f64) } else { 0.0 };
            geo.has_cell(i, j) && k > k_lo && k < geo.nz as f64
        };
        let probes = [
            [clear, 0.0, 0.0],
            [-clear, 0.0, 0.0],
            [0.0, clear, 0.0],
            [0.0, -clear, 0.0],
            [0.0, 0.0, clear],
            [0.0, 0.0, -clear],
        ];
        if !probes.iter().all(|d| inside([p[0] + d[0], p[1] + d[1], p[2] + d[2]])) {
            return Err(Error::case(
                if case.release.is_some() { "release.distance" } else { "capsule.position" },
                format!("{p:?}"),
                format!("a centre whose sphere of radius 1 + 2h = {clear:.3} a lies inside the fluid"),
            ));
        }
        Ok(())
    }

    /// The capsule's parameters for the solver, with its numerics from the case's `[numerics]`.
    pub fn params(&self, n: &Numerics) -> Result<crate::capsule::CapsuleParams> {
        use crate::membrane::{MembraneLaw, NeoHookean, Skalak};
        let law = match self.law {
            LawKind::NeoHookean => MembraneLaw::NeoHookean(NeoHookean::new(1.0)?),
            LawKind::Skalak => MembraneLaw::Skalak(Skalak::new(1.0, self.skalak_c.unwrap_or(1.0))?),
        };
        Ok(crate::capsule::CapsuleParams {
            ca: self.ca,
            law,
            eb: self.bending,
            kappa0: self.kappa0,
            level: self.mesh_level,
            stencil: self.bending_stencil,
            operator: self.bending_operator,
            force_area: self.force_area,
            numerics: crate::capsule::CapsuleNumerics {
                volume_correction: n.volume_correction,
                max_fold_angle: n.max_fold_angle,
                mesh_mobility: n.mesh_mobility,
            },
        })
    }
}

impl ReleaseSpec {
    /// The release centroid: on the primary arm's axis, Dc upstream of the corner entrance.
    pub fn centre(&self) -> [f64; 3] {
        [0.0, -W / 2.0 - self.distance, 0.0]
    }

    /// Centroid travel from the release point after which the next capsule is released.
    pub fn release_travel(&self) -> f64 {
        2.0 * (1.0 + self.spacing.unwrap_or(0.0))
    }

    fn validate(&self, case: &Case) -> Result<()> {
        if case.geometry.kind != GeometryKind::Corner {
            return Err(Error::case(
                "release",
                "given",
                "only for kind = \"corner\" (duct and shear: capsule.position)",
            ));
        }
        if case.capsule.is_none() {
            return Err(Error::case(
                "capsule",
                "missing",
                "a [capsule] section (the mechanics of the released capsules)",
            ));
        }
        let l_in = case.geometry.inlet_length.unwrap_or(0.0);
        let hi = l_in - RELEASE_INLET_CLEARANCE;
        if !(self.distance.is_finite() && self.distance >= 1.5 && self.distance <= hi) {
            return Err(Error::case(
                "release.distance",
                self.distance,
                format!(
                    "1.5 ≤ distance ≤ geometry.inlet_length − {RELEASE_INLET_CLEARANCE} = {hi} (a; the release centroid at least one duct width from the inlet plane)"
                ),
            ));
        }
        if !(1..=1000).contains(&self.count) {
            return Err(Error::case("release.count", self.count, "1 ≤ count ≤ 1000"));
        }
        match (self.count, self.spacing) {
            (1, _) => {}
            (_, None) => {
                return Err(Error::case(
                    "release.spacing",
                    "missing",
                    "required when count > 1: d0 with 0 < d0 ≤ 100 (a)",
                ))
            }
            (_, Some(d)) => range("release.spacing", d, 0.0, false, 100.0, "0 < spacing ≤ 100 (d0, a)")?,
        }
        if let Some(t) = self.prerelax {
            range("release.prerelax", t, 0.0, false, 200.0, "0 < prerelax ≤ 200 (a/U0 of the periodic duct run)")?;
            if self.count != 1 {
                return Err(Error::case(
                    "release.prerelax",
                    t,
                    "only with count = 1 (later capsules would be inserted into a flow the first one has disturbed)",
                ));
            }
            whole("release.prerelax_length", self.prerelax_length, 2.0 * W, 60.0)?;
            // the copied window [y − L/2, y + L/2] must lie in the primary arm, clear of the
            // inlet plane and of the corner
            let half = 0.5 * self.prerelax_length + 0.5;
            if self.distance < half || l_in - self.distance < half {
                return Err(Error::case(
                    "release.distance",
                    self.distance,
                    format!(
                        "with release.prerelax: prerelax_length/2 + 0.5 = {half} ≤ distance ≤ geometry.inlet_length − {half} = {} (a; the copied flow window stays in the primary arm)",
                        l_in - half
                    ),
                ));
            }
        } else if self.prerelax_length != default_prerelax_length() {
            return Err(Error::case("release.prerelax_length", self.prerelax_length, "only with release.prerelax"));
        }
        Ok(())
    }
}

/// Parameters derived from a valid case.
#[derive(Clone, Debug)]
pub struct Resolved {
    pub n_across: usize,
    pub h: f64,
    pub re_a: f64,
    pub geometry: Geometry,
    pub cells: usize,
    pub bounding_box_cells: usize,
    pub multigrid_levels: usize,
    /// Spacing (a) and cells in z of the coarsest multigrid level.
    pub coarsest_h: f64,
    pub coarsest_nz: usize,
    pub memory_bytes: usize,
    /// Of which the coarsest pressure factor (0 where the coarsest solve runs CG).
    pub coarse_factor_bytes: usize,
    /// Size of a checkpoint file (the fluid state; the membranes add little).
    pub checkpoint_bytes: usize,
    /// Δt from the CFL number with the developed-flow speed (a/U0).
    pub dt_cfl: f64,
    /// The explicit viscous limit that the implicit scheme does *not* need (for information).
    pub dt_viscous_explicit: f64,
}

impl Case {
    /// Read and validate a case file.
    pub fn load(path: impl AsRef<Path>) -> Result<Case> {
        Case::load_with(path, &[])
    }

    /// Read a case file, set the dotted keys of `sets` (`"numerics.mesh_mobility=0.1"`,
    /// `"capsule.bending_stencil=one-ring"`) in its TOML table, then validate. A value is read
    /// as a TOML value (number, boolean, array, quoted string) and, failing that, as a bare
    /// string. An unknown key is the same error as in the file itself.
    pub fn load_with(path: impl AsRef<Path>, sets: &[String]) -> Result<Case> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        if sets.is_empty() {
            return Case::parse(&text, &path.display().to_string());
        }
        let origin = format!("{} (with --set {})", path.display(), sets.join(", --set "));
        let parse_err = |message: String| Error::Parse { path: origin.clone(), message };
        let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| parse_err(e.to_string()))?;
        for set in sets {
            let (key, value) = parse_set(set)?;
            set_dotted(&mut table, &key, value)?;
        }
        let case: Case = toml::Value::Table(table).try_into().map_err(|e: toml::de::Error| parse_err(e.to_string()))?;
        case.validate()?;
        Ok(case)
    }

    /// Parse and validate case text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Case> {
        let case: Case =
            toml::from_str(text).map_err(|e| Error::Parse { path: origin.to_string(), message: e.to_string() })?;
        case.validate()?;
        Ok(case)
    }

    /// Check every field; the first violation is reported.
    pub fn validate(&self) -> Result<()> {
        if self.name.is_empty()
            || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
        {
            return Err(Error::case(
                "name",
                format!("{:?}", self.name),
                "a non-empty name of letters, digits, '_', '-', '.'",
            ));
        }
        range("physics.re", self.physics.re, 0.0, false, 200.0, "0 < re ≤ 200 (channel Reynolds number ρU0W/μ)")?;
        let g = &self.geometry;
        match g.kind {
            GeometryKind::Duct => {
                let len = g.length.ok_or_else(|| {
                    Error::case(
                        "geometry.length",
                        "missing",
                        "required for kind = \"duct\": periodic length in a, a whole number 1 ≤ length ≤ 1000",
                    )
                })?;
                whole("geometry.length", len, 1.0, 1000.0)?;
                for (f, v) in [("geometry.inlet_length", g.inlet_length), ("geometry.outlet_length", g.outlet_length)] {
                    if let Some(v) = v {
                        return Err(Error::case(f, v, "only for kind = \"corner\""));
                    }
                }
            }
            GeometryKind::Shear => {
                for (f, v) in [("geometry.gap", g.gap), ("geometry.width", g.width), ("geometry.length", g.length)] {
                    let v = v.ok_or_else(|| {
                        Error::case(f, "missing", "required for kind = \"shear\": a length in a, 3 ≤ value ≤ 100")
                    })?;
                    range(f, v, 3.0, true, 100.0, "3 ≤ value ≤ 100 (a)")?;
                }
                let nz = g.gap.unwrap_or(0.0) * self.numerics.cells_per_diameter as f64 / 2.0;
                if (nz - nz.round()).abs() > 1e-9 || scene::shear::coarsening_multiple(nz.round() as usize) < 4 {
                    return Err(Error::case(
                        "geometry.gap",
                        g.gap.unwrap_or(0.0),
                        "a gap whose cell count gap·cells_per_diameter/2 is a whole number with at least two exact halvings (e.g. 6, 8, 12 a)",
                    ));
                }
                for (f, v) in [("geometry.inlet_length", g.inlet_length), ("geometry.outlet_length", g.outlet_length)] {
                    if let Some(v) = v {
                        return Err(Error::case(f, v, "only for kind = \"corner\""));
                    }
                }
            }
            GeometryKind::Corner => {
                for f in ["geometry.inlet_length", "geometry.outlet_length"] {
                    let v = if f.ends_with("inlet_length") { g.inlet_length } else { g.outlet_length };
                    let v = v.ok_or_else(|| {
                        Error::case(
                            f,
                            "missing",
                            "required for kind = \"corner\": arm length in a, a whole number W = 3 ≤ length ≤ 1000",
                        )
                    })?;
                    whole(f, v, W, 1000.0)?;
                }
                if let Some(v) = g.length {
                    return Err(Error::case("geometry.length", v, "only for kind = \"duct\" or \"shear\""));
                }
            }
        }
        if g.kind == GeometryKind::Shear && g.mirror_z {
            return Err(Error::case(
                "geometry.mirror_z",
                true,
                "false for kind = \"shear\" (its moving walls make the flow antisymmetric in z)",
            ));
        }
        if g.kind != GeometryKind::Shear {
            for (f, v) in [("geometry.gap", g.gap), ("geometry.width", g.width)] {
                if let Some(v) = v {
                    return Err(Error::case(f, v, "only for kind = \"shear\""));
                }
            }
        }
        let n = &self.numerics;
        let cpd = n.cells_per_diameter;
        let halvings = cpd.is_power_of_two() || (cpd.is_multiple_of(3) && (cpd / 3).is_power_of_two());
        if !(4..=128).contains(&cpd) || !halvings {
            return Err(Error::case(
                "numerics.cells_per_diameter",
                cpd,
                "one of 4, 8, 12, 16, 24, 32, 48, 64, 96, 128 (cells across the duct = 1.5 × that = 3·2^k or 9·2^k, so that the multigrid levels coarsen exactly, by 2 and a 9 by 3, down to 3 cells across)",
            ));
        }
        // above ≈ 1 the explicit advection goes unstable; up to 2 is accepted for stress tests
        range("numerics.cfl", n.cfl, 0.0, false, 2.0, "0 < cfl ≤ 2")?;
        range("numerics.dt_max", n.dt_max, 0.0, false, 10.0, "0 < dt_max ≤ 10 (a/U0)")?;
        range("numerics.div_tol", n.div_tol, 1e-13, true, 1e-3, "1e-13 ≤ div_tol ≤ 1e-3 (max |div u| in U0/h)")?;
        range("numerics.visc_tol", n.visc_tol, 1e-13, true, 1e-2, "1e-13 ≤ visc_tol ≤ 1e-2")?;
        if !(1..=1000).contains(&n.max_cycles) {
            return Err(Error::case("numerics.max_cycles", n.max_cycles, "1 ≤ max_cycles ≤ 1000"));
        }
        let [ce, cb] = n.membrane_cfl;
        range("numerics.membrane_cfl[0]", ce, 0.0, false, 10.0, "0 < c_el ≤ 10")?;
        range("numerics.membrane_cfl[1]", cb, 0.0, false, 10.0, "0 < c_b ≤ 10")?;
        range(
            "numerics.spectral_cfl",
            n.spectral_cfl,
            0.0,
            false,
            2.0,
            "0 < spectral_cfl ≤ 2 (fraction of the AB2 edge 1/Λ)",
        )?;
        range(
            "numerics.spectral_interval",
            n.spectral_interval,
            0.0,
            false,
            100.0,
            "0 < spectral_interval ≤ 100 (a/U0)",
        )?;
        range("numerics.max_node_speed", n.max_node_speed, 0.0, false, 1e6, "0 < max_node_speed ≤ 1e6 (U0)")?;
        range("numerics.max_volume_drift", n.max_volume_drift, 0.0, false, 1.0, "0 < max_volume_drift ≤ 1")?;
        range("numerics.mesh_mobility", n.mesh_mobility, 0.0, true, 10.0, "0 ≤ mesh_mobility ≤ 10 (0 = off)")?;
        range("numerics.max_fold_angle", n.max_fold_angle, 30.0, true, 179.0, "30 ≤ max_fold_angle ≤ 179 (degrees)")?;
        if let Some(w) = &n.window {
            range("numerics.window.margin", w.margin, 0.0, false, 1000.0, "0 < margin ≤ 1000 (a)")?;
            range("numerics.window.base_tol", w.base_tol, 1e-12, true, 1e-2, "1e-12 ≤ base_tol ≤ 1e-2 (U0²/a)")?;
            if let Some(m) = w.base_cells_per_diameter {
                let n = n.cells_per_diameter;
                if m == 0 || !(n == 2 * m || n == 3 * m) {
                    return Err(Error::case(
                        "numerics.window.base_cells_per_diameter",
                        m,
                        format!(
                            "numerics.cells_per_diameter / 2 = {} or / 3 = {} (exactly)",
                            n as f64 / 2.0,
                            n as f64 / 3.0
                        ),
                    ));
                }
            }
            if g.kind != GeometryKind::Corner {
                return Err(Error::case(
                    "numerics.window",
                    "set",
                    "only for kind = \"corner\" (the base flow is the empty corner's)",
                ));
            }
            if n.initial != Initial::Steady {
                return Err(Error::case(
                    "numerics.initial",
                    format!("{:?}", n.initial).to_lowercase(),
                    "\"steady\" with numerics.window (the held cells must be a steady flow)",
                ));
            }
            if self.release.as_ref().is_some_and(|r| r.prerelax.is_some()) {
                return Err(Error::case("release.prerelax", "set", "unset with numerics.window"));
            }
        }
        if n.initial == Initial::Steady && g.kind != GeometryKind::Corner {
            return Err(Error::case("numerics.initial", "steady", "only for kind = \"corner\""));
        }
        let sweeps = self.solver.local_sweeps.unwrap_or(0);
        if sweeps > 16 {
            return Err(Error::case("solver.local_sweeps", sweeps, "0 ≤ local_sweeps ≤ 16 (0 = none)"));
        }
        if sweeps > 0 && self.solver.krylov == Krylov::Off {
            return Err(Error::case(
                "solver.local_sweeps",
                sweeps,
                "0 unless solver.krylov is \"pressure\" or \"all\" (local relaxation is part of the Krylov solves' preconditioner)",
            ));
        }
        if let Some(r) = &self.release {
            r.validate(self)?;
        }
        if let Some(c) = &self.capsule {
            c.validate(self)?;
        }
        let o = &self.output;
        if o.scalars_every == 0 {
            return Err(Error::case("output.scalars_every", 0, "≥ 1 (steps)"));
        }
        if !(o.slice_interval.is_finite() && o.slice_interval >= 0.0) {
            return Err(Error::case("output.slice_interval", o.slice_interval, "≥ 0 (a/U0; 0 = no slices)"));
        }
        let [lo, hi] = o.speed_range;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
            return Err(Error::case("output.speed_range", format!("[{lo}, {hi}]"), "[lo, hi] with 0 ≤ lo < hi (U0)"));
        }
        if !(o.mesh_interval.is_finite() && o.mesh_interval >= 0.0) {
            return Err(Error::case("output.mesh_interval", o.mesh_interval, "≥ 0 (a/U0; 0 = no meshes)"));
        }
        for (field, r, unit) in [
            ("output.sigma2_range", o.sigma2_range, "Gs"),
            ("output.pressure_range", o.pressure_range, "μU0/a"),
            ("output.vorticity_range", o.vorticity_range, "U0/a"),
        ] {
            if let Some([lo, hi]) = r {
                if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                    return Err(Error::case(field, format!("[{lo}, {hi}]"), format!("[lo, hi] with lo < hi ({unit})")));
                }
            }
        }
        if !(o.slice_arrows.is_finite() && (o.slice_arrows == 0.0 || o.slice_arrows >= self.grid_spacing())) {
            return Err(Error::case(
                "output.slice_arrows",
                o.slice_arrows,
                format!("0 (no arrows) or ≥ the grid spacing {:.4} a", self.grid_spacing()),
            ));
        }
        for (i, f) in o.slice_fields.iter().enumerate() {
            if o.slice_fields[..i].contains(f) {
                return Err(Error::case(
                    "output.slice_fields",
                    format!("{f:?}"),
                    "each of speed, pressure, vorticity at most once",
                ));
            }
        }
        let s = &self.stop;
        range("stop.t_end", s.t_end, 0.0, false, 1e6, "0 < t_end ≤ 1e6 (a/U0)")?;
        if s.max_steps == 0 {
            return Err(Error::case("stop.max_steps", 0, "≥ 1"));
        }
        if let Some(t) = s.steady_tol {
            range("stop.steady_tol", t, 0.0, false, 1.0, "0 < steady_tol ≤ 1 (max |∂u/∂t| in U0²/a)")?;
        }
        range("stop.max_speed", s.max_speed, 1.0, true, 1e6, "1 ≤ max_speed ≤ 1e6 (U0)")?;
        Ok(())
    }

    /// Colour range of σ2: the case's, or [0, 8 Ca]. σ2 scales with the viscous stress μU0 = Ca Gs/a;
    /// in the corner passages at 16 cells per diameter the area-weighted mean σ2 peaks at 5–8 Ca
    /// (docs/results.md), so 8 Ca keeps the membrane in range and saturates only the hot spots.
    pub fn sigma2_range(&self) -> [f64; 2] {
        self.output.sigma2_range.unwrap_or([0.0, 8.0 * self.capsule.as_ref().map_or(0.125, |c| c.ca)])
    }

    /// The Reynolds number of the momentum equation in units of a: Re/3 in the ducts (Re on W =
    /// 3a), Re_s itself in the shear box.
    pub fn re_a(&self) -> f64 {
        match self.geometry.kind {
            GeometryKind::Shear => self.physics.re,
            _ => self.physics.re / 3.0,
        }
    }

    /// Grid spacing h = 2a / cells_per_diameter, a.
    pub fn grid_spacing(&self) -> f64 {
        2.0 / self.numerics.cells_per_diameter as f64
    }

    /// Cells across the duct.
    pub fn n_across(&self) -> usize {
        (self.numerics.cells_per_diameter as usize * 3) / 2
    }

    /// The fluid geometry of this case.
    pub fn geometry(&self) -> Geometry {
        let n = self.n_across();
        let g = &self.geometry;
        let full = match g.kind {
            GeometryKind::Duct => scene::duct_geometry(n, g.length.unwrap_or(1.0)),
            GeometryKind::Corner => {
                scene::corner_geometry(n, g.inlet_length.unwrap_or(W), g.outlet_length.unwrap_or(W))
            }
            GeometryKind::Shear => {
                let gap = g.gap.unwrap_or(8.0);
                let nz = (gap * self.numerics.cells_per_diameter as f64 / 2.0).round() as usize;
                let wall = scene::shear::shear_wall_speed(1.0, gap);
                scene::shear::shear_geometry(nz, gap, g.width.unwrap_or(8.0), g.length.unwrap_or(8.0), wall)
            }
        };
        // validation keeps mirror_z to the ducts, whose cell count across is even
        match (g.mirror_z, scene::upper_half(&full)) {
            (true, Some(half)) => half,
            _ => full,
        }
    }

    /// Derived parameters, without allocating the fields.
    pub fn resolve(&self) -> Result<Resolved> {
        let geometry = self.geometry();
        let n = self.n_across();
        let h = geometry.h;
        let cells = geometry.cell_count();
        let (x0, x1) = geometry.x_extent();
        let bounding_box_cells = (x1 - x0) as usize * geometry.ny() * geometry.nz;
        let hierarchy = geometry.multigrid_hierarchy();
        let levels = hierarchy.len();
        let (coarsest_h, coarsest_nz) = hierarchy.last().map_or((h, geometry.nz), |g| (g.h, g.nz));
        // arrays: 7 per velocity component (u, u_old, u*, N, N_old, rhs, force) + p, ψ, div,
        // + multigrid residuals and coarse levels (≈ 1/7 extra each); faces ≈ cells
        // + the coarsest pressure level's band factor, built once (hundreds of MB where the
        // hierarchy stops at 9 cells across, 24 and 48 cells per diameter)
        let coarse_factor_bytes = crate::fluid::multigrid::coarsest_factor_bytes(&geometry)?;
        // a checkpoint file holds the fluid state (velocity, its old value, the old advection
        // term, the force: 4 × 3 components; pressure and ψ); it is streamed from the solver's
        // own arrays, so writing it needs no more memory
        let checkpoint_bytes = 8 * cells * 14;
        let re_a = self.re_a();
        // developed flow: |u| + |v| + |w| ≤ 2.1 U0 (duct centreline 2.096), the wall speed gap/2
        // in the shear box
        let top = match self.geometry.kind {
            GeometryKind::Shear => 0.5 * self.geometry.gap.unwrap_or(8.0),
            _ => 2.1,
        };
        let dt_cfl = (self.numerics.cfl * h / top).min(self.numerics.dt_max);
        // the Krylov solves' work arrays (r, r_old, z, p, q per solve that runs them; the zero
        // right-hand side is never written, so its pages stay shared): the pressure, and with
        // `krylov = "all"` the three velocity solves where they run V-cycles (α h² < 6 at the
        // CFL step, α ≈ 1.5 Re_a/Δt: low Re). Measured peak, Ca 0.35 at 32/L4: +44 MB at Re 50,
        // +194 MB at Re 0.01 (docs/performance.md, issue 41, item 4, second part).
        let viscous_cycles = crate::fluid::multigrid::runs_vcycles(1.5 * re_a / dt_cfl, h);
        let krylov_solves = usize::from(self.solver.krylov_pressure())
            + 3 * usize::from(self.solver.krylov_viscous() && viscous_cycles);
        // a window holds the base flow's velocity, advection history and pressure (7 arrays)
        let base = if self.numerics.window.is_some() { 7 } else { 0 };
        let memory_bytes = 8 * cells * (3 * 7 + 3 + 4 + 4 + 5 * krylov_solves + base) + coarse_factor_bytes;
        let _ = n;
        Ok(Resolved {
            n_across: geometry.nz,
            h,
            re_a,
            geometry,
            cells,
            bounding_box_cells,
            multigrid_levels: levels,
            coarsest_h,
            coarsest_nz,
            memory_bytes,
            coarse_factor_bytes,
            checkpoint_bytes,
            dt_cfl,
            dt_viscous_explicit: re_a * h * h / 6.0,
        })
    }

    /// Apply a command-line membrane-mesh override (an error without a capsule).
    pub fn with_mesh_level(mut self, level: Option<usize>) -> Result<Case> {
        if let Some(l) = level {
            match self.capsule.as_mut() {
                Some(c) => c.mesh_level = l,
                None => return Err(Error::case("capsule.mesh_level", l, "only for a case with a [capsule] section")),
            }
            self.validate()?;
        }
        Ok(self)
    }

    /// Apply a command-line force-weighting override ("reference" or "current"; an error
    /// without a capsule).
    pub fn with_force_area(mut self, name: Option<&str>) -> Result<Case> {
        if let Some(name) = name {
            let f = crate::membrane::ForceArea::from_name(name)
                .ok_or_else(|| Error::case("capsule.force_area", name, "\"reference\" or \"current\""))?;
            match self.capsule.as_mut() {
                Some(c) => c.force_area = f,
                None => {
                    return Err(Error::case("capsule.force_area", name, "only for a case with a [capsule] section"))
                }
            }
            self.validate()?;
        }
        Ok(self)
    }

    /// Apply the command-line `--mirror-z` (only switches it on).
    pub fn with_mirror_z(mut self, on: bool) -> Result<Case> {
        if on {
            self.geometry.mirror_z = true;
            self.validate()?;
        }
        Ok(self)
    }

    /// Apply a command-line resolution override.
    pub fn with_cells_per_diameter(mut self, cpd: Option<u32>) -> Result<Case> {
        if let Some(c) = cpd {
            self.numerics.cells_per_diameter = c;
            self.validate()?;
        }
        Ok(self)
    }
}

/// `KEY=VALUE` of `--set` → the dotted key and its TOML value (a bare word is a string).
fn parse_set(set: &str) -> Result<(String, toml::Value)> {
    let (key, raw) = set
        .split_once('=')
        .ok_or_else(|| Error::case("--set", set, "KEY=VALUE with a dotted key, e.g. numerics.mesh_mobility=0.1"))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|p| p.is_empty()) {
        return Err(Error::case("--set", set, "a dotted key such as numerics.cfl or capsule.bending_stencil"));
    }
    let raw = raw.trim();
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or_else(|| toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    Ok((key.to_string(), value))
}

/// Set `key` (dotted: `section.field`) in `table`, creating the sections on the way.
fn set_dotted(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<()> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().unwrap_or(key);
    let mut t = table;
    for (k, part) in parts.iter().enumerate() {
        let entry = t.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| Error::case("--set", key, format!("{} is a value, not a section", parts[..=k].join("."))))?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

fn range(field: &str, v: f64, lo: f64, lo_incl: bool, hi: f64, allowed: &str) -> Result<()> {
    let ok = v.is_finite() && (if lo_incl { v >= lo } else { v > lo }) && v <= hi;
    if ok {
        Ok(())
    } else {
        Err(Error::case(field, v, allowed))
    }
}

fn whole(field: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
    if !(v.is_finite() && v >= lo && v <= hi && v.fract() == 0.0) {
        return Err(Error::case(
            field,
            v,
            format!("a whole number of radii a with {lo} ≤ length ≤ {hi} (multigrid levels coarsen to h = a)"),
        ));
    }
    Ok(())
}

impl std::fmt::Display for Resolved {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let g = &self.geometry;
        let (x0, x1) = g.x_extent();
        writeln!(f, "  cells across (z)      {} (h = {:.6} a)", self.n_across, self.h)?;
        writeln!(f, "  grid (x × y × z)      {} × {} × {} cells (bounding box)", x1 - x0, g.ny(), g.nz)?;
        if g.mirror_z {
            writeln!(
                f,
                "  mirror plane          z = 0: the half z > 0 is solved (geometry.mirror_z), membranes whole"
            )?;
        }
        writeln!(
            f,
            "  fluid cells           {} stored ({:.1}% of the bounding box's {})",
            self.cells,
            100.0 * self.cells as f64 / self.bounding_box_cells.max(1) as f64,
            self.bounding_box_cells
        )?;
        writeln!(
            f,
            "  multigrid levels      {} (coarsest h = {:.3} a, nz = {})",
            self.multigrid_levels, self.coarsest_h, self.coarsest_nz
        )?;
        let mib = |b: usize| b as f64 / (1024.0 * 1024.0);
        writeln!(
            f,
            "  memory estimate       {:.1} MiB (coarsest pressure factor {:.1} MiB); a checkpoint file {:.1} MiB",
            mib(self.memory_bytes),
            mib(self.coarse_factor_bytes),
            mib(self.checkpoint_bytes)
        )?;
        writeln!(f, "  Re_a = Re/3           {:.6}", self.re_a)?;
        writeln!(f, "  dt (advective CFL)    {:.6} a/U0 at the developed-flow speed", self.dt_cfl)?;
        write!(f, "  dt explicit viscous   {:.3e} a/U0 (not needed: viscosity is implicit)", self.dt_viscous_explicit)
    }
}
