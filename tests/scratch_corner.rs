use capsule_view::fluid::{Fluid, FluidConfig, grid::Var, outlet_flux, section_flux};
use capsule_view::scene::{corner_geometry, profile::DuctProfile, W};

#[test]
fn corner_scratch() {
    for &re in &[0.01, 50.0] {
        let geo = corner_geometry(12, 6.0, 9.0);
        let cfg = FluidConfig { re_a: re / 3.0, visc_tol: 1e-6, div_tol: 1e-6, max_cycles: 30, flux_target: None };
        let prof = DuctProfile::new(W);
        let pf = |x: f64, z: f64| prof.velocity(x, z);
        let mut f = Fluid::new(geo, cfg, Some((&pf, W * W))).unwrap();
        f.set_velocity(|a, x| if a == 1 && x[1] < -1.5 { prof.velocity(x[0], x[2]) } else if a == 0 && x[0] > 1.5 { prof.velocity(x[1], x[2]) } else { 0.0 });
        let t0 = std::time::Instant::now();
        let mut steps = 0;
        loop {
            let m = f.max_components();
            let dt = 0.4 * f.geo.h / (m[0] + m[1] + m[2]);
            let st = f.step(dt);
            steps += 1;
            let r = f.rate_of_change();
            if steps % 200 == 0 {
                let qin = section_flux(&f.geo, f.layout(Var::V), &f.vel[1], 0).0;
                let qout = outlet_flux(&f.geo, f.layout(Var::U), &f.vel[0]);
                eprintln!("step {steps} t {:.2} r {r:.3e} qin {qin:.9} qout {qout:.9} visc {:?} p {:?} umax {:?}", f.time, st.visc.map(|s| s.cycles), st.pressure, m);
            }
            if r < 1e-5 || steps > 4000 { break; }
        }
        let div = f.divergence();
        let qin = section_flux(&f.geo, f.layout(Var::V), &f.vel[1], 0).0;
        let qout = outlet_flux(&f.geo, f.layout(Var::U), &f.vel[0]);
        eprintln!("Re {re}: steps {steps} t {:.2} wall {:.2}s qin {qin:.10} qout {qout:.10} rel {:e} div {:e}", f.time, t0.elapsed().as_secs_f64(), (qout-qin)/qin, div);
    }
}
