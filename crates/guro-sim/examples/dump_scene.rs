//! Writes a task's scene MJCF (and the robot file it includes) to a folder, e.g. to open it in
//! MuJoCo's `simulate` viewer:
//!
//! ```sh
//! cargo run -p guro-sim --example dump_scene -- stairs /tmp/stairs
//! ```
use guro_sim::{Task, make_task};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "incline".into());
    let dir = std::path::PathBuf::from(args.next().unwrap_or_else(|| ".".into()));
    let task = make_task(&name, 0)?;
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join("scene.xml"), task.scene_xml())?;
    for (file, contents) in task.included_files() {
        std::fs::write(dir.join(file), contents)?;
    }
    println!("wrote {}", dir.join("scene.xml").display());
    Ok(())
}
