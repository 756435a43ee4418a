use guro_sim::{World, make_task};
fn main() {
    let name = std::env::args().nth(1).unwrap_or("incline".into());
    let task = make_task(&name, 0).unwrap();
    let mut w = World::new(task.as_ref(), 0, 0);
    let d = w.data();
    println!("qpos0 {:?}", &d.qpos()[..7]);
    for s in 0..100 {
        let out = w.step_no_reset(task.as_ref(), &[0.0; 12]);
        let d = w.data();
        if s % 10 == 0 || out.done {
            println!(
                "t {:.2} q {:?} h {:.3} ncon {} terms {:?}",
                d.time(),
                &d.qpos()[..3],
                task.height_over_terrain(d),
                d.ncon(),
                task.cost_terms(d, &[0.0; 12], &[0.0; 12])
            );
            for c in d.contact() {
                print!("({},{}) ", c.geom[0], c.geom[1]);
            }
            println!();
        }
        if out.done {
            break;
        }
    }
}
