//! Builds JSBSim from the pinned PyPI source archive, once per target directory.
//!
//! Where the library comes from, in this order:
//! 1. `JSBSIM_LIB_DIR`: a directory holding a prebuilt static `libJSBSim.a`
//!    (its headers then come from the source archive below, which is still needed).
//! 2. A build from source into `<target>/jsbsim-cache/` (or `JSBSIM_CACHE_DIR`),
//!    shared by every profile, so `cargo build`, `cargo test` and
//!    `cargo build --release` compile the ~110 C++ files only once.
//!
//! Where the source comes from, in this order:
//! 1. `JSBSIM_SDIST`: a local copy of `jsbsim-1.3.3.tar.gz` (offline builds).
//! 2. The archive already in the cache.
//! 3. `python3 -m pip download` with `--require-hashes`.
//!
//! Every archive is checked against the pinned SHA-256 before it is unpacked.

use sha2::{Digest, Sha256};
use std::env;
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

const VERSION: &str = "1.3.3";
const SDIST_NAME: &str = "jsbsim-1.3.3.tar.gz";
const SDIST_SHA256: &str = "7b2b1f5dc3728f9c5fd98dc95da23c0b12fc31306142373f6d612ebf1a49f899";
/// Bump when the compile flags or the file list below change: it keys the cache.
const BUILD_KEY: &str = "o3-ndebug-v1";

fn main() {
    if let Err(e) = run() {
        // A build script reports by panicking; make the message the whole story.
        panic!("\njsbsim-sys: {e}\n");
    }
}

fn run() -> Result<(), String> {
    println!("cargo:rerun-if-env-changed=JSBSIM_SDIST");
    println!("cargo:rerun-if-env-changed=JSBSIM_LIB_DIR");
    println!("cargo:rerun-if-env-changed=JSBSIM_CACHE_DIR");
    println!("cargo:rerun-if-changed=shim/jsbsim_shim.cpp");
    println!("cargo:rerun-if-changed=build.rs");

    let out_dir = PathBuf::from(env::var("OUT_DIR").map_err(|e| e.to_string())?);
    let cache = cache_dir(&out_dir)?;
    fs::create_dir_all(&cache).map_err(|e| format!("cannot create {}: {e}", cache.display()))?;

    let archive = obtain_archive(&cache)?;
    let src_root = unpack(&archive, &cache)?;
    let src = src_root.join("src");

    let lib_dir = match env::var_os("JSBSIM_LIB_DIR") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            if !dir.join("libJSBSim.a").is_file() {
                return Err(format!("JSBSIM_LIB_DIR={} holds no libJSBSim.a", dir.display()));
            }
            dir
        }
        None => build_library(&src, &cache)?,
    };

    build_shim(&src, &out_dir)?;

    println!("cargo:rustc-link-search=native={}", out_dir.display());
    println!("cargo:rustc-link-lib=static=saa_jsbsim_shim");
    println!("cargo:rustc-link-search=native={}", lib_dir.display());
    println!("cargo:rustc-link-lib=static=JSBSim");
    println!("cargo:rustc-link-lib=dylib=stdc++");
    // Exported to dependents as DEP_JSBSIM_DATA_DIR / DEP_JSBSIM_VERSION.
    println!("cargo:data_dir={}", src_root.display());
    println!("cargo:version={VERSION}");
    Ok(())
}

/// `<target>/jsbsim-cache`, found from OUT_DIR = `<target>[/<triple>]/<profile>/build/<pkg>-<hash>/out`.
fn cache_dir(out_dir: &Path) -> Result<PathBuf, String> {
    if let Some(dir) = env::var_os("JSBSIM_CACHE_DIR") {
        return Ok(PathBuf::from(dir));
    }
    out_dir
        .ancestors()
        .nth(4)
        .map(|target| target.join("jsbsim-cache"))
        .ok_or_else(|| format!("unexpected OUT_DIR layout: {}", out_dir.display()))
}

fn sha256_of(path: &Path) -> Result<String, String> {
    let mut file = fs::File::open(path).map_err(|e| format!("cannot open {}: {e}", path.display()))?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = file.read(&mut buf).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hasher.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

fn verify(path: &Path) -> Result<(), String> {
    let got = sha256_of(path)?;
    if got == SDIST_SHA256 {
        Ok(())
    } else {
        Err(format!("{} has sha256 {got}, expected {SDIST_SHA256} (jsbsim=={VERSION} source archive)", path.display()))
    }
}

fn obtain_archive(cache: &Path) -> Result<PathBuf, String> {
    if let Some(local) = env::var_os("JSBSIM_SDIST") {
        let local = PathBuf::from(local);
        verify(&local)?;
        return Ok(local);
    }
    let cached = cache.join(SDIST_NAME);
    if cached.is_file() && verify(&cached).is_ok() {
        return Ok(cached);
    }
    let dl = cache.join(format!("download-{}", std::process::id()));
    fs::create_dir_all(&dl).map_err(|e| e.to_string())?;
    let reqs = dl.join("requirements.txt");
    fs::write(&reqs, format!("jsbsim=={VERSION} --hash=sha256:{SDIST_SHA256}\n")).map_err(|e| e.to_string())?;
    let python = env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let status = Command::new(&python)
        .args(["-m", "pip", "download", "--no-deps", "--no-binary", "jsbsim", "--require-hashes", "-r"])
        .arg(&reqs)
        .arg("-d")
        .arg(&dl)
        .arg("--quiet")
        .status()
        .map_err(|e| format!("cannot run `{python} -m pip` to fetch the JSBSim source ({e}); set JSBSIM_SDIST to a local {SDIST_NAME}"))?;
    if !status.success() {
        return Err(format!(
            "`{python} -m pip download jsbsim=={VERSION}` failed ({status}); set JSBSIM_SDIST to a local {SDIST_NAME} for offline builds"
        ));
    }
    let fetched = dl.join(SDIST_NAME);
    verify(&fetched)?;
    fs::rename(&fetched, &cached).map_err(|e| e.to_string())?;
    let _ = fs::remove_dir_all(&dl);
    Ok(cached)
}

/// Unpacks the archive once into `<cache>/jsbsim-1.3.3` (atomically, via a rename).
fn unpack(archive: &Path, cache: &Path) -> Result<PathBuf, String> {
    let dest = cache.join(format!("jsbsim-{VERSION}"));
    if dest.join("src/FGFDMExec.h").is_file() {
        return Ok(dest);
    }
    let tmp = cache.join(format!("unpack-{}", std::process::id()));
    let _ = fs::remove_dir_all(&tmp);
    let file = fs::File::open(archive).map_err(|e| e.to_string())?;
    tar::Archive::new(flate2::read::GzDecoder::new(file))
        .unpack(&tmp)
        .map_err(|e| format!("cannot unpack {}: {e}", archive.display()))?;
    match fs::rename(tmp.join(format!("jsbsim-{VERSION}")), &dest) {
        Ok(()) => {}
        Err(_) if dest.join("src/FGFDMExec.h").is_file() => {} // another build won the race
        Err(e) => {
            return Err(format!("cannot move the unpacked source into {}: {e}", dest.display()));
        }
    }
    let _ = fs::remove_dir_all(&tmp);
    Ok(dest)
}

/// The sources CMake's `libJSBSim` target compiles, found by walking `src/`.
fn sources(src: &Path) -> Result<(Vec<PathBuf>, Vec<PathBuf>), String> {
    // Not in any SOURCES list of JSBSim's CMakeLists: the executables' mains, the
    // MSIS self-test, expat's two files that xmltok.c #includes, and the
    // unmaintained trim-analysis / Nelder-Mead sources that no longer compile.
    const SKIP: &[&str] = &[
        "JSBSim.cpp",
        "JSBSim.minimal.cpp",
        "nrlmsise-00_test.c",
        "xmltok_impl.c",
        "xmltok_ns.c",
        "FGNelderMead.cpp",
        "FGSimplexTrim.cpp",
        "FGTrimAnalysis.cpp",
        "FGTrimAnalysisControl.cpp",
        "FGTrimmer.cpp",
    ];
    let mut cpp = Vec::new();
    let mut c = Vec::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in fs::read_dir(&dir).map_err(|e| e.to_string())? {
            let path = entry.map_err(|e| e.to_string())?.path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            if SKIP.contains(&name) {
                continue;
            }
            match path.extension().and_then(|e| e.to_str()) {
                Some("cpp" | "cxx") => cpp.push(path),
                Some("c") => c.push(path),
                _ => {}
            }
        }
    }
    cpp.sort();
    c.sort();
    Ok((cpp, c))
}

fn build_library(src: &Path, cache: &Path) -> Result<PathBuf, String> {
    let lib_dir = cache.join(format!("lib-{VERSION}-{BUILD_KEY}"));
    if lib_dir.join("libJSBSim.a").is_file() {
        return Ok(lib_dir);
    }
    let (cpp, c) = sources(src)?;
    let tmp = cache.join(format!("build-{}", std::process::id()));
    let _ = fs::remove_dir_all(&tmp);
    fs::create_dir_all(&tmp).map_err(|e| e.to_string())?;

    // Optimised like CMake's Release build (the PyPI wheel), whatever the profile.
    let c_objects = cc::Build::new()
        .files(&c)
        .include(src)
        .include(src.join("simgear/xml"))
        .opt_level(3)
        .debug(false)
        .define("NDEBUG", None)
        .warnings(false)
        .out_dir(tmp.join("c"))
        .cargo_metadata(false)
        .try_compile_intermediates()
        .map_err(|e| format!("compiling JSBSim's C sources failed: {e}"))?;

    let mut build = cc::Build::new();
    build
        .cpp(true)
        .std("c++17")
        .files(&cpp)
        .include(src)
        .define("JSBSIM_VERSION", Some(format!("\"{VERSION}\"").as_str()))
        .opt_level(3)
        .debug(false)
        .define("NDEBUG", None)
        .warnings(false)
        .out_dir(&tmp)
        .cargo_metadata(false);
    for object in &c_objects {
        build.object(object);
    }
    build.try_compile("JSBSim").map_err(|e| format!("compiling JSBSim's C++ sources failed: {e}"))?;

    let final_tmp = cache.join(format!("lib-{}", std::process::id()));
    let _ = fs::remove_dir_all(&final_tmp);
    fs::create_dir_all(&final_tmp).map_err(|e| e.to_string())?;
    fs::rename(tmp.join("libJSBSim.a"), final_tmp.join("libJSBSim.a")).map_err(|e| e.to_string())?;
    match fs::rename(&final_tmp, &lib_dir) {
        Ok(()) => {}
        Err(_) if lib_dir.join("libJSBSim.a").is_file() => {
            let _ = fs::remove_dir_all(&final_tmp);
        }
        Err(e) => {
            return Err(format!("cannot move libJSBSim.a into {}: {e}", lib_dir.display()));
        }
    }
    let _ = fs::remove_dir_all(&tmp);
    Ok(lib_dir)
}

fn build_shim(src: &Path, out_dir: &Path) -> Result<(), String> {
    cc::Build::new()
        .cpp(true)
        .std("c++17")
        .file("shim/jsbsim_shim.cpp")
        .include(src)
        .warnings(false) // JSBSim's own headers are noisy; the shim is small enough to read
        .define("JSBSIM_VERSION", Some(format!("\"{VERSION}\"").as_str()))
        .opt_level(2)
        .out_dir(out_dir)
        .cargo_metadata(false)
        .try_compile("saa_jsbsim_shim")
        .map_err(|e| format!("compiling the C shim failed: {e}"))
}
