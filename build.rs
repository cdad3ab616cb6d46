//! Generates the MuJoCo bindings from the system headers and wires the libtorch rpath.
//!
//! The bindings are generated at build time (never committed) so that they always match the
//! `libmujoco-dev` that is installed; the project pins MuJoCo 2.2.2 and checks the version
//! constant of the header.

use std::env;
use std::path::{Path, PathBuf};

const MUJOCO_HEADER: &str = "/usr/include/mujoco/mujoco.h";
const MUJOCO_VERSION: i64 = 222;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    git_revision();
    println!("cargo:rerun-if-env-changed=MUJOCO_INCLUDE");
    let header = env::var("MUJOCO_INCLUDE")
        .map(|dir| PathBuf::from(dir).join("mujoco.h"))
        .unwrap_or_else(|_| PathBuf::from(MUJOCO_HEADER));
    if !header.exists() {
        fail(&format!(
            "MuJoCo headers not found at {}: install the Debian package `libmujoco-dev` (apt-get install libmujoco-dev), or run scripts/setup",
            header.display()
        ));
    }
    let include_dir = header.parent().expect("header has a parent").to_path_buf();
    check_version(&include_dir.join("mujoco.h"));
    generate_bindings(&header, &include_dir);
    println!("cargo:rustc-link-lib=dylib=mujoco");
    link_libtorch_rpath();
}

fn fail(message: &str) -> ! {
    eprintln!("error: {message}");
    println!("cargo:warning={message}");
    std::process::exit(1);
}

/// A header from another MuJoCo release compiles but silently changes struct layouts the
/// safe layer relies on, so a mismatch is refused here.
fn check_version(header: &Path) {
    let text = std::fs::read_to_string(header).unwrap_or_default();
    let found = text
        .lines()
        .find_map(|line| line.trim().strip_prefix("#define mjVERSION_HEADER"))
        .and_then(|v| v.trim().parse::<i64>().ok());
    match found {
        Some(MUJOCO_VERSION) => {}
        Some(other) => fail(&format!(
            "{} declares mjVERSION_HEADER {other}; simpl is written against MuJoCo 2.2.2 ({MUJOCO_VERSION}): install Debian's libmujoco-dev 2.2.2",
            header.display()
        )),
        None => fail(&format!(
            "{} has no mjVERSION_HEADER: is it MuJoCo's header? install libmujoco-dev",
            header.display()
        )),
    }
}

fn generate_bindings(header: &Path, include_dir: &Path) {
    let bindings = bindgen::Builder::default()
        .header(header.display().to_string())
        .clang_arg(format!("-I{}", include_dir.display()))
        .allowlist_function("mj_.*|mju_.*|mjv_.*|mjr_.*")
        .allowlist_type("mj.*")
        .allowlist_var("mj.*")
        // The error and warning hooks are declared by hand in `ffi.rs` with the C-unwind ABI,
        // which lets the Rust handler unwind out of MuJoCo instead of letting it call exit().
        .blocklist_item("mju_user_error|mju_user_warning")
        .override_abi(bindgen::Abi::CUnwind, "mj_.*|mju_.*|mjv_.*|mjr_.*")
        .derive_default(false)
        .layout_tests(false)
        .generate_comments(false)
        .prepend_enum_name(false)
        .generate()
        .unwrap_or_else(|e| fail(&format!("bindgen failed on {}: {e}", header.display())));
    let out = PathBuf::from(env::var("OUT_DIR").expect("OUT_DIR")).join("mujoco_bindings.rs");
    bindings
        .write_to_file(&out)
        .unwrap_or_else(|e| fail(&format!("cannot write {}: {e}", out.display())));
}

/// The checkout's revision, baked into the binary (`SIMPL_GIT_REVISION`): a copy of the binary
/// kept for a long run records the commit it was built from, not whichever is checked out when
/// it runs. `-dirty` when the sources it is built from differ from that commit.
fn git_revision() {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let built_from = ["src", "build.rs", "Cargo.toml", "Cargo.lock", "mjcf"];
    for dir in [
        git(&["rev-parse", "--git-dir"]),
        git(&["rev-parse", "--git-common-dir"]),
    ]
    .into_iter()
    .flatten()
    {
        for file in ["HEAD", "refs/heads", "packed-refs"] {
            println!(
                "cargo:rerun-if-changed={}",
                Path::new(&dir).join(file).display()
            );
        }
    }
    for path in built_from {
        println!("cargo:rerun-if-changed={path}");
    }
    let revision = match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(head) => {
            let mut status = vec!["status", "--porcelain", "--untracked-files=no", "--"];
            status.extend(built_from);
            if git(&status).is_some_and(|s| !s.is_empty()) {
                format!("{head}-dirty")
            } else {
                head
            }
        }
        None => "unknown".into(),
    };
    println!("cargo:rustc-env=SIMPL_GIT_REVISION={revision}");
}

/// torch-sys links libtorch dynamically but does not record where it lives; an rpath to the
/// project-local wheel lets the binaries run without LD_LIBRARY_PATH.
fn link_libtorch_rpath() {
    println!("cargo:rerun-if-env-changed=DEP_TORCH_SYS_LIBTORCH_LIB");
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    let lib = env::var("DEP_TORCH_SYS_LIBTORCH_LIB")
        .map(PathBuf::from)
        .or_else(|_| env::var("LIBTORCH").map(|p| PathBuf::from(p).join("lib")));
    if let Ok(lib) = lib {
        let lib = lib.canonicalize().unwrap_or(lib);
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    }
}
