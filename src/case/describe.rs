//! The description `capsule-view check` prints of a valid case: the resolved grid, the capsule
//! and its membrane model, the release, the mesh-scale mobility, the membrane's Δt limit at the
//! rest shape (the spectral rate Λ of the linearised membrane, or the heuristic formulas) and the
//! stop rules.

use super::Case;
use crate::error::Result;
use std::path::Path;

impl Case {
    /// The lines of `check`'s description of this case, read from `file`.
    pub fn describe(&self, file: &Path) -> Result<Vec<String>> {
        let c = self;
        let mut lines = Vec::new();
        let r = c.resolve()?;
        lines.push(format!("case {} ({}): valid", c.name, file.display()));
        if !c.description.is_empty() {
            lines.push(format!("  {}", c.description));
        }
        lines.push(format!("  geometry              {:?}, Re = {}", c.geometry.kind, c.physics.re));
        lines.push(format!("{r}"));
        lines.push(match (c.solver.krylov, c.solver.local_sweeps()) {
            (crate::case::Krylov::Off, _) => "  linear solvers        multigrid V-cycles (solver.krylov = \"off\")".to_string(),
            (k, 0) => format!("  linear solvers        conjugate gradients preconditioned by one V-cycle (solver.krylov = \"{}\")", k.name()),
            (k, n) => format!(
                "  linear solvers        conjugate gradients preconditioned by one V-cycle (solver.krylov = \"{}\") with {n} local red–black sweeps where the residual is large",
                k.name()
            ),
        });
        if let Some(w) = &c.numerics.window {
            let geo = c.geometry();
            let block = geo.multigrid_hierarchy().last().map_or(1, |g| (g.h / geo.h).round() as i32);
            let start = match (&c.release, c.capsule.as_ref().and_then(|k| k.position)) {
                (Some(rel), _) => Some(rel.centre()),
                (None, p) => p,
            };
            lines.push(format!(
                "  fine window           margin {} a around each capsule, in blocks of {block} cells ({} a); the rest held at the steady base flow (to max|∂u/∂t| < {:.1e})",
                w.margin,
                block as f64 * geo.h,
                w.base_tol
            ));
            if let Some(m) = w.base_cells_per_diameter {
                lines.push(format!(
                    "  base flow grid        {m} cells per diameter, interpolated to {} (the held cells carry that grid's error)",
                    c.numerics.cells_per_diameter
                ));
            }
            if let Some(p) = start {
                let win = crate::fluid::window::Window::around(
                    &[([p[0] - 1.0, p[1] - 1.0], [p[0] + 1.0, p[1] + 1.0])],
                    w.margin,
                    geo.h,
                    [geo.origin[0], geo.origin[1]],
                    block,
                );
                let active: usize = geo
                    .rows
                    .iter()
                    .enumerate()
                    .map(|(j, row)| (row.x0..row.x1).filter(|&i| win.active(i, j as i32)).count())
                    .sum::<usize>()
                    * geo.nz;
                let b = win.boxes[0];
                lines.push(format!(
                    "  window at release     cells i {}..{}, j {}..{}: {active} of {} fluid cells ({:.1} %) solved for",
                    b.i0,
                    b.i1,
                    b.j0,
                    b.j1,
                    geo.cell_count(),
                    100.0 * active as f64 / geo.cell_count() as f64
                ));
            }
        }
        if let Some(cap) = &c.capsule {
            let mesh = crate::membrane::Mesh::icosphere(cap.mesh_level)?;
            let nodes = mesh.n_nodes();
            let edge = crate::membrane::geometry::edge_stats(&mesh, &mesh.positions)?.min;
            let he = edge.max(r.h);
            let [ce, cb] = c.numerics.membrane_cfl;
            lines.push(format!(
            "  capsule               Ca = {} (on Gs), {:?}, forces weighted by the {} area{}, Eb/(Gs a²) = {}, κ0 = {} /a ({} operator, {} curvature fit), mesh level {} ({nodes} nodes, shortest edge {edge:.3} a = {:.2} h)",
            cap.ca,
            cap.law,
            cap.force_area.name(),
            if cap.force_area == crate::membrane::ForceArea::Current { " (the study's code)" } else { " (consistent)" },
            cap.bending,
            cap.kappa0,
            cap.bending_operator.name(),
            cap.bending_stencil.name(),
            cap.mesh_level,
            edge / r.h
        ));
            match (&c.release, cap.position) {
                (Some(rel), _) => {
                    lines.push(format!(
                    "  release               {} capsule(s) at {:?} a (Dc = {} a before the corner entrance), next one after a centroid travel of {} a; removed 2 a before the outlet",
                    rel.count,
                    rel.centre(),
                    rel.distance,
                    rel.release_travel()
                ));
                    if let Some(t) = rel.prerelax {
                        lines.push(format!(
                        "  pre-relaxation        capsule and flow from a periodic duct of length {0} a run for {t} a/U0 (copied over {0} a around the release point)",
                        rel.prerelax_length
                    ));
                    }
                }
                (None, Some(p)) => lines.push(format!("  capsule centre        {p:?} a")),
                (None, None) => {}
            }
            if c.numerics.mesh_mobility > 0.0 {
                lines.push(format!(
                "  mesh-scale mobility   β = {}: nodes also move by β (I − n nᵀ)(F − a f̄)/(6π Ca √a), the sub-kernel flow of the load's mesh-scale part (numerics.mesh_mobility; in Λ below)",
                c.numerics.mesh_mobility
            ));
            } else {
                lines.push(
                    "  mesh-scale mobility   off (numerics.mesh_mobility = 0): the plain IB node velocity".to_string(),
                );
            }
            let bend = if cap.bending > 0.0 {
                format!("{:.3e}", cb * cap.ca * he.powi(3) / cap.bending)
            } else {
                "none".into()
            };
            let heuristic = format!("elastic {:.3e}, bending {bend} a/U0", ce * cap.ca * he);
            match c.numerics.membrane_limit {
                crate::case::MembraneLimit::Heuristic => {
                    lines.push(format!("  membrane dt limits    heuristic: {heuristic} (at rest shape)"))
                }
                crate::case::MembraneLimit::Spectral => {
                    let mut m = crate::membrane::Mesh::sphere(cap.mesh_level, 1.0)?;
                    m.set_reference_to_current();
                    let mut caps = crate::capsule::Capsule::unattached(0, cap.params(&c.numerics)?, m)?;
                    let rate = caps.estimate_rate(r.h)?;
                    lines.push(format!(
                    "  membrane dt limit     spectral: Λ = {rate:.3e} U0/a at the rest shape → Δt ≤ {} · 1/Λ = {:.3e} a/U0, re-estimated every {} a/U0 as the membrane loads (heuristic, not applied: {heuristic})",
                    c.numerics.spectral_cfl,
                    caps.dt_spectral(c.numerics.spectral_cfl),
                    c.numerics.spectral_interval
                ));
                }
            }
        }
        lines.push(format!(
            "  stop                  t_end = {} a/U0, max_steps = {}, steady_tol = {:?}",
            c.stop.t_end, c.stop.max_steps, c.stop.steady_tol
        ));
        Ok(lines)
    }
}
