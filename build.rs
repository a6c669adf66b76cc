//! Embeds every `envs/*.toml` plant file into the binary, so `--plant NAME`
//! works from any directory and a new plant needs no Rust change; and stamps
//! the build with `CPSBENCH_BUILD_ID`, a hash of the sources that compute
//! results (see `cpsbench::BUILD_ID`).

use std::{env, fs, path::Path};

fn main() {
    let dir = Path::new(&env::var("CARGO_MANIFEST_DIR").unwrap()).join("envs");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut entries: Vec<_> = fs::read_dir(&dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .collect()
        })
        .unwrap_or_default();
    entries.sort();
    let mut out = String::from("&[\n");
    for p in &entries {
        println!("cargo:rerun-if-changed={}", p.display());
        let name = p.file_stem().unwrap().to_string_lossy();
        out.push_str(&format!(
            "    ({name:?}, include_str!({:?})),\n",
            p.display().to_string()
        ));
    }
    out.push(']');
    let dest = Path::new(&env::var("OUT_DIR").unwrap()).join("builtin_plants.rs");
    fs::write(dest, out).unwrap();
    build_id(Path::new(&env::var("CARGO_MANIFEST_DIR").unwrap()));
}

/// FNV-1a over the path and bytes of every file under `src/` and `envs/` and
/// of `Cargo.lock`, in sorted order: the same commit gives the same id on every
/// machine, and any change to the code, a plant or a dependency gives another.
fn build_id(root: &Path) {
    let mut files = Vec::new();
    for d in ["src", "envs"] {
        println!("cargo:rerun-if-changed={}", root.join(d).display());
        collect(&root.join(d), &mut files);
    }
    println!(
        "cargo:rerun-if-changed={}",
        root.join("Cargo.lock").display()
    );
    files.push(root.join("Cargo.lock"));
    files.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for f in &files {
        let rel = f
            .strip_prefix(root)
            .unwrap_or(f)
            .to_string_lossy()
            .replace('\\', "/");
        for b in rel
            .bytes()
            .chain([0])
            .chain(fs::read(f).unwrap_or_default())
        {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    println!("cargo:rustc-env=CPSBENCH_BUILD_ID={h:016x}");
}

fn collect(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    let Ok(rd) = fs::read_dir(dir) else { return };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            collect(&p, out);
        } else {
            out.push(p);
        }
    }
}
