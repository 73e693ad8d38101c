//! The README's three tutorials, run as written: every `sh` block under
//! their headings, in a fresh folder that sees the repository's scenarios and
//! suites, with the built `saa-sim` and `saa-fc-emu` first on PATH.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::repo;

/// The ```sh blocks between `## {heading}` and the next `## `.
fn sh_blocks(readme: &str, heading: &str) -> Vec<String> {
    let start = readme.find(&format!("\n## {heading}\n")).unwrap_or_else(|| panic!("README has no ## {heading}"));
    let body = &readme[start + 4 + heading.len()..];
    let body = &body[..body.find("\n## ").unwrap_or(body.len())];
    body.split("```sh\n").skip(1).map(|b| b[..b.find("```").expect("a closed block")].to_owned()).collect()
}

fn run_tutorial(heading: &str) -> (PathBuf, String) {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let blocks = sh_blocks(&readme, heading);
    assert!(!blocks.is_empty(), "{heading}: no sh block");
    let dir = tempfile::tempdir().unwrap().keep();
    for shared in ["scenarios", "suites"] {
        std::os::unix::fs::symlink(repo().join(shared), dir.join(shared)).unwrap();
    }
    let bin = Path::new(env!("CARGO_BIN_EXE_saa-sim")).parent().unwrap().to_owned();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    let mut printed = String::new();
    for block in blocks {
        let o = Command::new("bash")
            .args(["-euo", "pipefail", "-c", &block])
            .current_dir(&dir)
            .env("PATH", &path)
            .output()
            .unwrap();
        let out = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        assert!(o.status.success(), "{heading}: the block\n{block}\nfailed ({:?}):\n{out}", o.status.code());
        printed += &out;
    }
    (dir, printed)
}

#[test]
fn your_first_scenario_works_as_written() {
    let (dir, out) = run_tutorial("Your first scenario");
    assert!(out.contains("ok  my-crossing.toml (my-crossing)"), "{out}");
    assert!(out.contains("verdict      PASS"), "{out}");
    for f in ["summary.json", "telemetry.mcap", "report.html"] {
        assert!(dir.join("out/my-crossing").join(f).is_file(), "{f}");
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_suite_in_ci_works_as_written() {
    let (dir, out) = run_tutorial("A suite in CI");
    for f in ["out/ci/suite.json", "out/ci/runs.jsonl", "out/ci/index.html", "out/junit.xml"] {
        assert!(dir.join(f).is_file(), "{f}: {out}");
    }
    for printed in ["wrote        out/ci/suite.json", "report       out/ci/index.html", "junit        out/junit.xml"] {
        assert!(out.contains(printed), "the summary names {printed}: {out}");
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_bench_test_works_as_written() {
    let (dir, out) = run_tutorial("A bench test with a flight controller");
    assert!(out.contains("udp:127.0.0.1:14650 (realtime)") && out.contains(" 0 bad, 0 retries, 0 time-outs"), "{out}");
    assert!(out.contains("(paced; ") && out.contains("verdict      PASS"), "{out}");
    std::fs::remove_dir_all(dir).ok();
}
