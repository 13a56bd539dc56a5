//! A finished multi-process run leaves no process and no shared-memory file behind.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

use crate::util::{
    arg, assert_pids_gone, coordinator, pid_exists, read_summary, run_dir_pid, run_dirs, shm_base,
    shm_entries_for, shm_files, spawned_here, summary_pids, topology,
};

/// Whether `name` is a run id as the coordinator names run directories (16 hex digits).
fn is_run_id(name: &str) -> bool {
    name.len() == 16 && name.bytes().all(|b| b.is_ascii_hexdigit())
}

/// The run id inside `cosync_<id>_...`.
fn file_run_id(name: &str) -> Option<&str> {
    let id = name.strip_prefix("cosync_")?.get(..16)?;
    (is_run_id(id) && name.as_bytes().get(23) == Some(&b'_')).then_some(id)
}

#[test]
fn multi_process_run_leaves_no_processes_or_shared_memory() {
    let dirs_before = run_dirs();
    let files_before = shm_files();

    let out = tempfile::tempdir().unwrap();
    let topo = topology("fig2-right");
    let args = [
        "run",
        arg(&topo),
        "--steps",
        "500",
        "--stage-timeout",
        "60",
        "-q",
        "--out",
        arg(out.path()),
    ];
    let mut child = coordinator()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the coordinator");
    let pid = child.id();

    // Find this run's directory: the one whose coordinator.pid is our child. It exists from
    // before the participants start until after they are reaped.
    // While it runs, its iceoryx2 data segments must show up as /dev/shm/cosync_<id>_*
    // (so that the check below looks in the right place).
    let mut run_id: Option<String> = None;
    let mut saw_segment = false;
    let status = loop {
        match &run_id {
            None => {
                run_id = run_dirs()
                    .into_iter()
                    .filter(|n| is_run_id(n))
                    .find(|n| run_dir_pid(n) == Some(pid));
            }
            Some(id) if !saw_segment => {
                let prefix = format!("cosync_{id}_");
                saw_segment = shm_files().iter().any(|f| f.starts_with(&prefix));
            }
            Some(_) => {}
        }
        if let Some(status) = child.try_wait().expect("try_wait") {
            break status;
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let output = child.wait_with_output().expect("collect output");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        status.success(),
        "`coordinator {}` failed ({status}):\n{stderr}",
        args.join(" ")
    );
    let run_id = run_id.unwrap_or_else(|| {
        panic!(
            "never saw a run directory in {} with coordinator.pid = {pid}",
            shm_base().display()
        )
    });

    assert!(
        saw_segment,
        "never saw a /dev/shm/cosync_{run_id}_* file while run {run_id} ran"
    );

    // The coordinator removed every file of its run before exiting.
    let left = shm_entries_for(&run_id);
    assert!(
        left.is_empty(),
        "run {run_id} left {} shared-memory entries, e.g. {:?}",
        left.len(),
        &left[..left.len().min(5)]
    );

    // Every participant process is gone.
    let summary = read_summary(out.path());
    assert_eq!(summary["status"], "completed", "{summary:#}");
    let pids = summary_pids(&summary);
    assert_eq!(pids.len(), 13, "{pids:?}");
    assert_pids_gone(&pids);

    // Whatever appeared meanwhile and is still there a second later belongs to a run that is
    // still going (other tests run concurrently). Only leftovers of coordinators this test
    // binary started and that have exited, or cosync_<id>_ files without any run directory,
    // are leaks.
    let new_dirs: BTreeSet<String> = run_dirs().difference(&dirs_before).cloned().collect();
    let new_files: BTreeSet<String> = shm_files().difference(&files_before).cloned().collect();
    std::thread::sleep(Duration::from_secs(1));
    let dirs_now = run_dirs();
    let files_now = shm_files();
    let mut leaks = Vec::new();
    for d in new_dirs.intersection(&dirs_now) {
        // The directory is checked again after the coordinator is known to be gone: a
        // coordinator removes its directory before it exits.
        if let Some(p) = run_dir_pid(d)
            && spawned_here(p)
            && !pid_exists(p)
            && shm_base().join(d).exists()
        {
            leaks.push(format!(
                "{}/{d} (coordinator {p} has exited)",
                shm_base().display()
            ));
        }
    }
    let orphan = |f: &str| {
        file_run_id(f).is_some_and(|id| !shm_base().join(id).exists())
            && Path::new("/dev/shm").join(f).exists()
    };
    let suspects: Vec<&String> = new_files
        .intersection(&files_now)
        .filter(|f| orphan(f))
        .collect();
    if !suspects.is_empty() {
        // A run removes its directory, then its files: give one that is finishing time.
        std::thread::sleep(Duration::from_millis(500));
    }
    for f in suspects {
        if orphan(f) {
            leaks.push(format!("/dev/shm/{f} (no run directory {})", &f[7..23]));
        }
    }
    assert!(
        leaks.is_empty(),
        "leftover shared-memory entries:\n  {}",
        leaks.join("\n  ")
    );
}
