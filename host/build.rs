//! Records MuJoCo's folder as the run-time library path of the binaries that link it, so they
//! start without LD_LIBRARY_PATH (cargo overrides one set in .cargo/config.toml): the tests and
//! benches (the simulator is their dev-dependency) and, with the `sim` feature only, `nod`
//! itself. A robot build (no `sim`) carries no path into the checkout and needs no MuJoCo.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg-tests=-Wl,-rpath,{dir}");
        println!("cargo::rustc-link-arg-benches=-Wl,-rpath,{dir}");
        if std::env::var_os("CARGO_FEATURE_SIM").is_some() {
            println!("cargo::rustc-link-arg-bins=-Wl,-rpath,{dir}");
        }
    }
}
