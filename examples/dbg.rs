use duffsweep::config::*;
use duffsweep::models::*;
fn main() {
    let inp = SweepInputs { ranges: vec![(Input::Phi0, Some("0.5pi".into()))], t_end: Some(std::env::args().nth(1).unwrap()), t_measure: Some("50".into()), ..Default::default() };
    let cfg = SweepConfig::from_inputs(&inp).unwrap();
    let ctx = duffsweep::gpu::GpuContext::open(false).unwrap().unwrap();
    let mut g = duffsweep::gpu::GpuEnsemble::new(ctx).unwrap();
    let inputs = duffsweep::sweep::grid::chunk_inputs(&cfg, 0, 1);
    let t = g.run(&cfg, &inputs).unwrap(); println!("dispatches {}", g.last_dispatches);
    let c = duffsweep::cpu::run_one::<f32>(&cfg, &inputs[0]);
    println!("measure_step {} total {}", cfg.measure_step(), cfg.total_steps());
    for (k, n) in duffsweep::layout::STATE_F_FIELDS.iter().enumerate() { println!("{n} {} {}", t[0].floats()[k], c.floats()[k]); }
    println!("{:?} {:?}", t[0].ints(), c.ints());
    let sim = duffsweep::cpu::sim_for::<f32>(&cfg);
    let p = duffsweep::sweep::grid::traj_params::<f32>(&inputs[0]);
    let mut tt = duffsweep::kernels::ensemble::init_traj(&p, &sim, 1.0, 0.0, 0.0, 0.0);
    let mut best = (1e9f32, 0u32);
    for k in 0..sim.total_steps { duffsweep::kernels::ensemble::advance(&mut tt, &p, &sim, k); let d = (tt.x - t[0].x).abs() + (tt.v - t[0].v).abs(); if d < best.0 { best = (d, k + 1); } }
    println!("closest cpu step count {:?}", best);
}
#[allow(dead_code)]
fn find() {}
