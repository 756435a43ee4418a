use guro_sim::{Task, make_task};
fn main() {
    let name = std::env::args().nth(1).unwrap_or("incline".into());
    let task = make_task(&name, 0).unwrap();
    std::fs::write(format!("/tmp/scene_{name}.xml"), task.scene_xml()).unwrap();
    for (f, c) in task.included_files() {
        std::fs::write(format!("/tmp/{f}"), c).unwrap();
    }
}
