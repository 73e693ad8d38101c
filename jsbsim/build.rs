//! Packs JSBSim's runtime data (stock aircraft, engines, systems from the source
//! archive) plus this project's own aircraft (`../aircraft`) into one archive that
//! the library embeds, so an installed `saa-sim` needs no data path from the user.

use sha2::{Digest, Sha256};
use std::env;
use std::fs;
use std::path::{Path, PathBuf};

fn main() {
    let jsbsim_root = PathBuf::from(env::var("DEP_JSBSIM_DATA_DIR").expect("jsbsim-sys exports its data dir"));
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let ours = manifest.join("../aircraft");
    println!("cargo:rerun-if-changed={}", ours.display());
    println!("cargo:rerun-if-changed=build.rs");

    // (path inside the archive, file on disk), sorted so the archive is reproducible.
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    for dir in ["aircraft", "engine", "systems"] {
        collect(&jsbsim_root.join(dir), dir, &mut files);
    }
    // Ours overlays stock data of the same name.
    collect(&ours, "aircraft", &mut files);
    files.sort_by(|a, b| a.0.cmp(&b.0));
    files.dedup_by(|later, earlier| {
        if later.0 == earlier.0 {
            // keep the overlay (pushed last, so it is `later`) in the retained slot
            std::mem::swap(later, earlier);
            true
        } else {
            false
        }
    });

    let out = PathBuf::from(env::var("OUT_DIR").unwrap()).join("jsbsim-data.tar.gz");
    let mut hasher = Sha256::new();
    {
        let file = fs::File::create(&out).unwrap();
        let gz = flate2::write::GzEncoder::new(file, flate2::Compression::default());
        let mut builder = tar::Builder::new(gz);
        builder.mode(tar::HeaderMode::Deterministic);
        for (name, path) in &files {
            let bytes = fs::read(path).unwrap();
            hasher.update(name.as_bytes());
            hasher.update([0]);
            hasher.update(&bytes);
            let mut header = tar::Header::new_gnu();
            header.set_size(bytes.len() as u64);
            header.set_mode(0o644);
            header.set_mtime(0);
            header.set_cksum();
            builder.append_data(&mut header, name, bytes.as_slice()).unwrap();
        }
        builder.into_inner().unwrap().finish().unwrap();
    }
    let digest: String = hasher.finalize().iter().take(8).map(|b| format!("{b:02x}")).collect();
    println!("cargo:rustc-env=SAA_JSBSIM_DATA_KEY={}-{digest}", env::var("DEP_JSBSIM_VERSION").unwrap());
}

fn collect(dir: &Path, prefix: &str, files: &mut Vec<(String, PathBuf)>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = format!("{prefix}/{}", entry.file_name().to_string_lossy());
        if path.is_dir() {
            collect(&path, &name, files);
        } else if path.is_file() {
            files.push((name, path));
        }
    }
}
