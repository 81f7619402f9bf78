//! With the `gnn` feature the binaries link libtorch from the PyPI torch wheel: record its folder as the rpath, so
//! that they run without LD_LIBRARY_PATH. torch-sys says where it found libtorch (its `links = "tch"` metadata).
fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if let Ok(dir) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
