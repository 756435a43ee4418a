# Sourced by the project's scripts: MuJoCo set-up and build environment.
scripts/install-mujoco
# A user-prefix install (non-root) lives in ~/.local.
if [ -f "$HOME/.local/lib/pkgconfig/mujoco.pc" ]; then
  export PKG_CONFIG_PATH="$HOME/.local/lib/pkgconfig${PKG_CONFIG_PATH:+:$PKG_CONFIG_PATH}"
  export LD_LIBRARY_PATH="$HOME/.local/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
fi
# Reuse one build cache outside the clone (CI runs in fresh clones).
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/guro-rs/target}"
