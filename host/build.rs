//! Records MuJoCo's folder as the run-time library path of this crate's tests and benches, so
//! they start without LD_LIBRARY_PATH (cargo overrides one set in .cargo/config.toml).
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
