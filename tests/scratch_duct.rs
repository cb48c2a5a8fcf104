use capsule_view::fluid::{Fluid, FluidConfig, grid::{Var, Status}, slot_position};
use capsule_view::scene::{duct_geometry, profile::DuctProfile, W};

#[test]
fn duct_scratch() {
    for &re in &[1.0] {
    for &n in &[12usize, 24] {
        let geo = duct_geometry(n, 1.0);
        let cfg = FluidConfig { re_a: re / 3.0, visc_tol: 1e-8, div_tol: 1e-8, max_cycles: 30, flux_target: Some(W * W) };
        let mut f = Fluid::new(geo, cfg, None).unwrap();
        f.set_velocity(|a, _| if a == 1 { 1.0 } else { 0.0 });
        let t0 = std::time::Instant::now();
        let mut steps = 0;
        loop {
            let m = f.max_components();
            let dt = 0.4 * f.geo.h / (m[0] + m[1] + m[2]);
            let st = f.step(dt);
            steps += 1;
            let r = f.rate_of_change();
            if steps % 500 == 0 { eprintln!("step {steps} r {r:e} {:?}", st.visc[1]); }
            if r < 1e-6 || steps > 20000 { break; }
        }
        let p = DuctProfile::new(W);
        let l = f.layout(Var::V);
        let mut e2 = 0.0; let mut n2 = 0.0; let mut emax: f64 = 0.0;
        for (c, col) in l.columns.iter().enumerate() {
            if col.j != 0 || col.status != Status::Unknown { continue; }
            for k in 0..l.nzv {
                let x = slot_position(&f.geo, l, c as u32, k);
                let ex = p.velocity(x[0], x[2]);
                let v = f.vel[1][l.base(c as u32) + k];
                e2 += (v - ex).powi(2); n2 += 1.0; emax = emax.max((v-ex).abs());
            }
        }
        // centreline by averaging the four central faces
        let c = n as i32 / 2;
        let mut um = 0.0;
        for (i, k) in [(c-1, c-1), (c-1, c), (c, c-1), (c, c)] {
            um += f.vel[1][l.base(l.col_at(i, 0).unwrap()) + k as usize] / 4.0;
        }
        let hh = f.geo.h/2.0; let ex4 = p.velocity(hh, hh);
        let cub = |a: f64, b: f64, c: f64, d: f64| (-a + 9.0*b + 9.0*c - d)/16.0;
        let g = |i: i32, k: i32| f.vel[1][l.base(l.col_at(i, 0).unwrap()) + k as usize];
        let rows: Vec<f64> = (c-2..c+2).map(|i| cub(g(i,c-2), g(i,c-1), g(i,c), g(i,c+1))).collect();
        let ucub = cub(rows[0], rows[1], rows[2], rows[3]);
        eprintln!("central faces: discrete avg {um:.7} exact at faces {ex4:.7} rel err {:.4}%, cubic centre {ucub:.7} rel {:.4}%", (um-ex4)/ex4*100.0, (ucub-2.096256)/2.096256*100.0);
        eprintln!("Re {re} n {n}: steps {steps} wall {:.2}s L2 {:.3e} max {:.3e} ucl {:.7} drive*W2 {:.5} div {:e}", t0.elapsed().as_secs_f64(), (e2/n2).sqrt(), emax, um, f.drive * 9.0, f.divergence());
    }}
}
