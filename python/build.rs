//! The extension links MuJoCo (the simulated head): records its folder as the library's
//! run-time path, as host/build.rs does for `nod`, so `import nod` needs no LD_LIBRARY_PATH.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg-cdylib=-Wl,-rpath,{dir}");
    }
}
