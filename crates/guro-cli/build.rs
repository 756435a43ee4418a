//! Bakes an rpath to MuJoCo's library directory into the `guro` binary when MuJoCo lives
//! outside the loader's default search path (e.g. `scripts/install-mujoco --prefix ~/.local`),
//! so the binary runs without LD_LIBRARY_PATH.

use std::process::Command;

fn main() {
    println!("cargo::rerun-if-env-changed=PKG_CONFIG_PATH");
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let dir = std::env::var("MUJOCO_DYNAMIC_LINK_DIR").ok().or_else(|| {
        let out = Command::new("pkg-config").args(["--variable=libdir", "mujoco"]).output().ok()?;
        out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
    });
    if let Some(dir) = dir {
        let system = ["/usr/lib", "/usr/local/lib", "/lib", "/usr/lib/x86_64-linux-gnu"];
        if !dir.is_empty() && !system.contains(&dir.as_str()) {
            println!("cargo::rustc-link-arg-bins=-Wl,-rpath,{dir}");
        }
    }
}
