//! SocketCAN on vcan: this machine kind's kernel has no CAN, so the closed
//! loop over `can:vcan0` and `canfd:vcan0` runs inside a QEMU VM with a stock
//! Debian kernel (`scripts/vcan-vm`), and must give the in-process telemetry
//! hash. In the same VM, pydronecan on vcan0 flies the loop as a DroneCAN
//! autopilot over `can:vcan0,dronecan`, and the C example board
//! (`boards/c`) over `can:vcan0` flies its pty flight's trajectory.
//! `SAA_SKIP_VM=1` skips it explicitly.

use std::path::Path;
use std::process::Command;

mod common;
use common::repo;

/// `scripts/kmod-order --depends TABLE MODULE...`: the order, or the error text.
fn kmod_order(table: &str, wanted: &[&str]) -> Result<Vec<String>, String> {
    let path = std::env::temp_dir().join(format!("saa-kmod-{}-{}.txt", std::process::id(), wanted.join("+")));
    std::fs::write(&path, table).unwrap();
    let out =
        Command::new(repo().join("scripts/kmod-order")).arg("--depends").arg(&path).args(wanted).output().unwrap();
    let _ = std::fs::remove_file(&path);
    match out.status.success() {
        true => Ok(String::from_utf8_lossy(&out.stdout).lines().map(str::to_owned).collect()),
        false => Err(String::from_utf8_lossy(&out.stderr).into_owned()),
    }
}

/// The `depends=` fields of Debian's 6.1.0-58-amd64 modules (from its package).
const KERNEL_6_1_0_58: &str = "\
virtio depends=virtio_ring
virtio_ring depends=
virtio_pci depends=virtio_ring,virtio_pci_modern_dev,virtio_pci_legacy_dev,virtio
virtio_pci_legacy_dev depends=
virtio_pci_modern_dev depends=
netfs depends=
fscache depends=netfs
9pnet depends=
9pnet_virtio depends=virtio,9pnet,virtio_ring
9p depends=9pnet,fscache,netfs
can depends=
can_raw depends=can
can_dev depends=
vcan depends=can-dev
";

#[test]
fn kernel_modules_load_after_what_they_depend_on() {
    let wanted = ["virtio_pci", "9pnet_virtio", "9p", "can", "can_raw", "can_dev", "vcan"];
    let order = kmod_order(KERNEL_6_1_0_58, &wanted).unwrap();
    let at = |m: &str| order.iter().position(|o| o == m).unwrap_or_else(|| panic!("{m} missing from {order:?}"));
    for line in KERNEL_6_1_0_58.lines() {
        let (module, deps) = line.split_once(" depends=").unwrap();
        for dep in deps.split(',').filter(|d| !d.is_empty()) {
            assert!(at(&dep.replace('-', "_")) < at(module), "{dep} must load before {module}: {order:?}");
        }
    }
    // The edge that broke the fixed list, the dependencies pulled in, each module once.
    assert!(at("virtio_ring") < at("virtio"));
    assert_eq!(order.len(), 14, "{order:?}");
    // Asked for in another order, the same constraints hold and ties keep the order asked.
    assert_eq!(kmod_order(KERNEL_6_1_0_58, &["vcan", "can_raw"]).unwrap(), ["can_dev", "vcan", "can", "can_raw"]);
}

#[test]
fn kernel_module_ordering_skips_builtins_and_names_what_is_wrong() {
    // A kernel with virtio built in: nothing to load for it.
    let builtin =
        "builtin virtio\nbuiltin virtio_ring\n9pnet depends=\n9pnet_virtio depends=virtio,9pnet,virtio_ring\n";
    assert_eq!(kmod_order(builtin, &["9pnet_virtio"]).unwrap(), ["9pnet", "9pnet_virtio"]);
    let missing = kmod_order("vcan depends=can-dev\n", &["vcan"]).unwrap_err();
    assert!(missing.contains("can_dev not found (needed by vcan)"), "{missing}");
    let cycle = kmod_order("a depends=b\nb depends=a\n", &["a"]).unwrap_err();
    assert!(cycle.contains("cycle: a -> b -> a"), "{cycle}");
    let bad = kmod_order("vcan can-dev\n", &["vcan"]).unwrap_err();
    assert!(bad.contains(":1: expected"), "{bad}");
}

/// The C board over a pty on the host: the run's telemetry hash.
fn board_over_pty(board: &Path, sim: &str, scenario: &Path, out: &Path) -> String {
    use std::io::{BufRead, BufReader};
    let mut child =
        Command::new(board).arg("--pty").stdout(std::process::Stdio::piped()).spawn().expect("the C board starts");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let pty = line.trim().strip_prefix("pty ").unwrap_or_else(|| panic!("no pty: {line:?}")).to_owned();
    let run = Command::new(sim)
        .args(["run", scenario.to_str().unwrap(), "--no-vision", "--fc", &format!("serial:{pty}")])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(child.wait().unwrap().success());
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    hash(&out.join("summary.json"))
}

fn hash(summary: &Path) -> String {
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap();
    s["telemetry_sha256"].as_str().unwrap().to_owned()
}

#[test]
fn the_loop_over_socketcan_in_a_vm_matches_the_in_process_run() {
    if std::env::var("SAA_SKIP_VM").is_ok_and(|v| v == "1") {
        eprintln!("SAA_SKIP_VM=1: skipping the SocketCAN VM test");
        return;
    }
    // Under /tmp, which the VM sees at the same path (the host root over 9p).
    let dir = std::env::temp_dir().join(format!("saa-vcan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml"))
        .unwrap()
        .replace("duration_s = 60.0", "duration_s = 8.0");
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, text).unwrap();
    let sim = env!("CARGO_BIN_EXE_saa-sim");
    let emu = env!("CARGO_BIN_EXE_saa-fc-emu");
    // The C example board (boards/c), and its flight over a pty on the host for reference.
    let board_out = repo().join("target/boards-c");
    let built = Command::new("make")
        .args(["-C", "boards/c", "board", &format!("OUT={}", board_out.display())])
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(built.status.success(), "{}", String::from_utf8_lossy(&built.stderr));
    let board = board_out.join("saa-board-c");
    let board_pty = board_over_pty(&board, sim, &scenario, &dir.join("board-c-pty"));

    let host = Command::new(sim)
        .args(["run", scenario.to_str().unwrap(), "--no-vision", "--out", dir.join("host").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(host.status.success(), "{}", String::from_utf8_lossy(&host.stderr));

    // The DroneCAN leg needs the reference Python (scripts/setup-python).
    let py = (!std::env::var("SAA_SKIP_PYTHON").is_ok_and(|v| v == "1")).then(|| repo().join(".venv/bin/python"));
    let dronecan_leg = match &py {
        Some(py) => format!(
            "{py} {peer} {d}/dronecan-cmds.json vcan0 > {d}/peer.log 2> {d}/peer.err &\n\
             until grep -q iface {d}/peer.log; do sleep 0.2; done\n\
             {sim} run {s} --no-vision --fc can:vcan0,dronecan --out {d}/dronecan > {d}/sim-dronecan.log 2>&1\n\
             wait\n",
            py = py.display(),
            peer = repo().join("tests/python/dronecan_peer.py").display(),
            d = dir.display(),
            s = scenario.display()
        ),
        None => String::new(),
    };
    let script = dir.join("in-vm.sh");
    std::fs::write(
        &script,
        format!(
            "set -e\n\
             for mode in can canfd; do\n\
               flag=; [ $mode = canfd ] && flag=--fd\n\
               {emu} --can vcan0 $flag > {d}/emu-$mode.log 2>&1 &\n\
               sleep 1\n\
               {sim} run {s} --no-vision --fc $mode:vcan0 --out {d}/$mode > {d}/sim-$mode.log 2>&1\n\
               wait\n\
             done\n\
             {board} --can vcan0 > {d}/board-c.log 2>&1 &\n\
             sleep 1\n\
             {sim} run {s} --no-vision --fc can:vcan0 --out {d}/board-c > {d}/sim-board-c.log 2>&1\n\
             wait\n\
             {dronecan_leg}",
            d = dir.display(),
            s = scenario.display(),
            board = board.display()
        ),
    )
    .unwrap();
    let vm = Command::new(repo().join("scripts/vcan-vm")).arg(&script).output().unwrap();
    // Which kernel ran, and why the VM gave up if it did, come first.
    let vm_stderr = String::from_utf8_lossy(&vm.stderr);
    for line in vm_stderr.lines().filter(|l| l.starts_with("vcan-vm:")) {
        eprintln!("{line}");
    }
    let log = |name: &str| std::fs::read_to_string(dir.join(name)).unwrap_or_default();
    assert!(
        vm.status.success(),
        "VM run failed:\n{}\n{}\nsim: {}\nemulator: {}",
        String::from_utf8_lossy(&vm.stdout),
        String::from_utf8_lossy(&vm.stderr),
        log("sim-can.log"),
        log("emu-can.log")
    );
    if py.is_some() {
        let s: serde_json::Value = serde_json::from_str(&log("dronecan/summary.json"))
            .unwrap_or_else(|e| panic!("{e}: {}\n{}", log("sim-dronecan.log"), log("peer.err")));
        let link = &s["link"];
        assert_eq!(link["spec"], "can:vcan0,dronecan");
        assert_eq!((link["timeouts"].as_u64(), link["failsafe_steps"].as_u64()), (Some(0), Some(0)), "{link}");
        // The peer's three deliberately malformed transfers, and nothing else.
        assert_eq!(link["counters"]["rx_bad"], 3, "{link}");
        let report: serde_json::Value = serde_json::from_str(log("peer.log").lines().last().unwrap()).unwrap();
        assert!(report["bad"].as_array().unwrap().is_empty(), "{report}");
        assert_eq!(report["commands"], link["steps"], "pydronecan answered every RawIMU: {report}");
    }
    // The C board over vcan: a whole run, nothing bad, its pty flight's hash.
    let c: serde_json::Value = serde_json::from_str(&log("board-c/summary.json"))
        .unwrap_or_else(|e| panic!("{e}: {}\n{}", log("sim-board-c.log"), log("board-c.log")));
    let link = &c["link"];
    assert_eq!((link["counters"]["rx_bad"].as_u64(), link["timeouts"].as_u64()), (Some(0), Some(0)), "{link}");
    assert_eq!(link["mode"], "lockstep", "{link}");
    assert!(
        log("board-c.log").contains("session ended") && log("board-c.log").contains("0 bad frames"),
        "{}",
        log("board-c.log")
    );
    assert_eq!(
        c["telemetry_sha256"].as_str(),
        Some(board_pty.as_str()),
        "the C board over vcan flew another trajectory than over a pty"
    );
    let reference = hash(&dir.join("host/summary.json"));
    for mode in ["can", "canfd"] {
        assert_eq!(hash(&dir.join(mode).join("summary.json")), reference, "{mode}:vcan0 flew another trajectory");
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(mode).join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["link"]["counters"]["rx_bad"], 0);
        assert!(s["link"]["spec"].as_str().unwrap().starts_with(mode));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
