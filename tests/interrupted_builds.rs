//! Crash loops leave no litter: a database build killed with SIGKILL (the server's
//! first-start build of the default database, or `build-db`) leaves its temporary
//! `.database.bin.<pid>.<n>.tmp`, and the next start or build removes it; a live
//! concurrent build's temporary is kept. Runs the real binary
//! (`CARGO_BIN_EXE_shapecomplete`) on temporary folders; imports `database` to open what
//! was built.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use shapecomplete::conventions::CLASSES;
use shapecomplete::database::Database;

/// How long a build may take to create its temporary, or a server to log a line.
const PATIENCE: Duration = Duration::from_secs(120);

/// One build at a time: a 2-core CI machine runs these next to the other tests.
static SERIAL: Mutex<()> = Mutex::new(());

fn models_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"))
}

/// The temporary files (`.*.tmp`) in `dir`.
fn temporaries(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut found: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with('.') && n.ends_with(".tmp"))
        })
        .collect();
    found.sort();
    found
}

/// Waits until `child` has a temporary in `dir` that is not in `known`, and returns it;
/// fails clearly when the child exits first or nothing appears in time.
fn wait_for_temporary(child: &mut Child, dir: &Path, known: &[PathBuf]) -> PathBuf {
    let t0 = Instant::now();
    loop {
        if let Some(p) = temporaries(dir).into_iter().find(|p| !known.contains(p)) {
            return p;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "the build exited ({status}) before a temporary file appeared in {}",
                dir.display()
            );
        }
        assert!(
            t0.elapsed() < PATIENCE,
            "no temporary file appeared in {} within {PATIENCE:?}",
            dir.display()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// SIGKILL: no destructor, no clean-up of any kind runs.
fn kill_9(mut child: Child) {
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "{status}");
}

fn build_db(out: &Path, per_class: usize) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_shapecomplete"));
    cmd.arg("build-db")
        .arg("--out")
        .arg(out)
        .args(["--per-class", &per_class.to_string()])
        .arg("--models")
        .arg(models_dir())
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    cmd
}

/// `serve` on `database` (port 0, JSON logs into the file `log`).
fn serve(database: &Path, log: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_shapecomplete"))
        .args(["serve", "--listen", "127.0.0.1:0", "--log-format", "json"])
        .arg("--models")
        .arg(models_dir())
        .arg("--database")
        .arg(database)
        .env("RUST_LOG", "info")
        .stdout(std::fs::File::create(log).unwrap())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("the server binary starts")
}

/// Waits until the server's log `log` says it removed `path`, and returns that line.
fn wait_for_removal(log: &Path, path: &Path) -> serde_json::Value {
    let t0 = Instant::now();
    loop {
        let text = std::fs::read_to_string(log).unwrap_or_default();
        let found = text
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .find(|v| {
                v["message"]
                    .as_str()
                    .is_some_and(|m| m.starts_with("removed a stale temporary file"))
                    && v["path"].as_str() == path.to_str()
            });
        if let Some(v) = found {
            return v;
        }
        assert!(
            t0.elapsed() < PATIENCE,
            "the server did not log the removal of {} within {PATIENCE:?}:\n{text}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_server_killed_while_it_builds_leaves_nothing_after_the_next_start() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let root = tempfile::tempdir().unwrap();
    let db = root.path().join("database");

    // The first start builds the default database; killed, it leaves its temporary.
    let (log1, log2) = (root.path().join("1.log"), root.path().join("2.log"));
    let mut first = serve(&db, &log1);
    let litter = wait_for_temporary(&mut first, &db, &[]);
    kill_9(first);
    assert!(litter.exists(), "{}", litter.display());
    assert!(!db.join("database.json").exists());

    // The next start removes it (and says so), then builds again; killed too.
    let mut second = serve(&db, &log2);
    let removed = wait_for_removal(&log2, &litter);
    assert!(removed["bytes"].is_u64(), "{removed}");
    assert!(!litter.exists());
    let litter = wait_for_temporary(&mut second, &db, &[]);
    kill_9(second);
    assert!(litter.exists());

    // `build-db` into the folder removes the second one and leaves a database.
    let status = build_db(&db, 1).status().unwrap();
    assert!(status.success(), "{status}");
    assert_eq!(temporaries(&db), Vec::<PathBuf>::new());
    let opened = Database::open(&db).unwrap();
    assert_eq!(opened.len(), CLASSES.len());
}

#[test]
fn a_live_build_keeps_its_temporary_and_a_killed_one_goes_on_the_next_start() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let root = tempfile::tempdir().unwrap();
    let db = root.path().join("database");

    // A long build (killed long before it ends) and, meanwhile, a short one into the
    // same folder: two pods on one volume. The short one keeps the live temporary.
    let mut long = build_db(&db, 64).spawn().unwrap();
    let live = wait_for_temporary(&mut long, &db, &[]);
    let status = build_db(&db, 1).status().unwrap();
    assert!(status.success(), "{status}");
    assert!(
        long.try_wait().unwrap().is_none(),
        "the long build ended early"
    );
    assert_eq!(temporaries(&db), vec![live.clone()]);
    assert_eq!(Database::open(&db).unwrap().len(), CLASSES.len());

    // Killed, it leaves the temporary beside a finished database; the server's next
    // start removes it although the database is there, and serves that database.
    kill_9(long);
    assert!(live.exists());
    let log = root.path().join("serve.log");
    let mut server = serve(&db, &log);
    wait_for_removal(&log, &live);
    assert_eq!(temporaries(&db), Vec::<PathBuf>::new());
    server.kill().unwrap();
    server.wait().unwrap();
    assert_eq!(Database::open(&db).unwrap().len(), CLASSES.len());
}
