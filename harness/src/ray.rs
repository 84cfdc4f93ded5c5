//! The Ray executor: units run on a Ray cluster, one `bench worker` per Ray actor.
//!
//! `bench` starts the venv's python on `cluster/ray_driver.py`, which connects to the cluster
//! (`ray.init(address=...)`), starts one actor per CPU slot (each actor runs a `bench worker`
//! subprocess on its node) and relays the worker protocol of [`crate::workers`] unchanged: the
//! same request line per unit goes to a worker, the worker's own reply line comes back, in
//! completion order. Faults use Ray's mechanisms (the driver's module docs): a dead worker or
//! actor is restarted and its unit retried once; a unit that failed twice is an `Err` outcome with
//! the reason. Every unit index gets at most one outcome (a duplicate would be dropped).
//!
//! Nodes must have the project installed at the same path as the driver (`scripts/setup`). The
//! files units read and write (the cache, run folders) must either be on a file system every
//! node sees at that path, or travel through a shared dir ([`crate::cluster_share`], `--shared-dir`):
//! then each unit's paths are rewritten to the shared dir's mirror before it is sent, staged in
//! before the batch and copied back before its outcome is handed on.
use crate::cluster_share::{Named, SharedDir, Staged};
use crate::errors::{BenchError, Result};
use crate::executor::{Executor, Unit, UnitResult};
use crate::workers::log_tail;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::io::{BufRead, BufReader, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::Mutex;
use std::time::Duration;

/// The environment variable Ray itself reads the cluster address from.
pub const ADDRESS_ENV: &str = "RAY_ADDRESS";

#[derive(Debug, Clone)]
pub struct RayOptions {
    /// `host:port` of the head node's GCS (what `ray start --head` prints).
    pub address: String,
    pub root: PathBuf,
    /// Driver and worker logs (`ray-driver.log`, `ray-worker-<slot>.log`, `ray-pids.jsonl`).
    pub log_dir: PathBuf,
    /// The `bench` binary the actors start; defaults to the running one.
    pub exe: Option<PathBuf>,
    /// At most this many slots (default: every CPU of the cluster).
    pub workers: Option<usize>,
    /// Files units name under the cache or the run folder go through this folder
    /// (`--shared-dir`); the actors' logs go there too. Without it, those paths themselves
    /// must be on a file system every node mounts at the same path.
    pub shared: Option<SharedDir>,
}

impl RayOptions {
    pub fn new(root: PathBuf, address: String) -> Self {
        RayOptions {
            address,
            log_dir: crate::paths::cache_dir(&root).join("logs"),
            root,
            exe: None,
            workers: None,
            shared: None,
        }
    }
}

/// Driver -> bench.
#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
enum FromDriver {
    Ready { slots: usize, nodes: usize },
    Done { id: u64, output: serde_json::Value },
    Failed { id: u64, reason: String },
    Fatal { reason: String },
    BatchDone,
}

/// Bench -> driver (`Run` is the worker protocol's request, forwarded as it is).
#[derive(Debug, Serialize)]
#[serde(rename_all = "snake_case")]
enum ToDriver<'a> {
    Run {
        id: u64,
        kind: &'a str,
        payload: &'a serde_json::Value,
    },
    Go,
    Shutdown,
}

struct Driver {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
}

pub struct RayExecutor {
    address: String,
    slots: usize,
    nodes: usize,
    log: PathBuf,
    driver: Mutex<Option<Driver>>,
    shared: Option<(SharedDir, crate::paths::DirLock)>,
}

fn ray_err(address: &str, reason: impl Into<String>) -> BenchError {
    BenchError::Ray {
        address: address.to_string(),
        reason: reason.into(),
    }
}

/// Checks that something accepts connections at `host:port` (within 3 s), so a wrong address is
/// refused at once, in one line, before anything is started or written.
pub fn check_address(address: &str) -> Result<()> {
    if address.trim().is_empty() {
        return Err(BenchError::invalid("--ray-address", "empty address"));
    }
    if address.contains("://") {
        return Err(ray_err(
            address,
            "give the head's host:port (Ray Client ray:// addresses are not supported; run bench on a cluster node)",
        ));
    }
    let addrs: Vec<_> = address
        .to_socket_addrs()
        .map_err(|e| ray_err(address, format!("not a host:port ({e})")))?
        .collect();
    let mut last = String::from("no address resolved");
    for a in addrs {
        match TcpStream::connect_timeout(&a, Duration::from_secs(3)) {
            Ok(_) => return Ok(()),
            Err(e) => last = format!("nothing listening ({e})"),
        }
    }
    Err(ray_err(address, last))
}

impl RayExecutor {
    /// Connects to the cluster and starts the actors (one `bench worker` each); fails in one
    /// line naming the address when no cluster answers there.
    pub fn connect(mut opts: RayOptions) -> Result<Self> {
        check_address(&opts.address)?;
        let shared = match opts.shared.take() {
            Some(s) => {
                let lock = crate::cluster_share::lock(&s)?;
                opts.log_dir = s.log_dir();
                Some((s, lock))
            }
            None => None,
        };
        let python = crate::paths::venv_python(&opts.root)?;
        let exe = match &opts.exe {
            Some(e) => e.clone(),
            None => std::env::current_exe().map_err(|e| BenchError::io("current exe", e))?,
        };
        std::fs::create_dir_all(&opts.log_dir).map_err(|e| BenchError::io(&opts.log_dir, e))?;
        let log = opts.log_dir.join("ray-driver.log");
        let err = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log)
            .map_err(|e| BenchError::io(&log, e))?;
        let mut cmd = Command::new(&python);
        cmd.args(["-m", "cluster.ray_driver", "--address", &opts.address])
            .arg("--exe")
            .arg(&exe)
            .arg("--root")
            .arg(&opts.root)
            .arg("--log-dir")
            .arg(&opts.log_dir)
            .arg("--workers")
            .arg(opts.workers.unwrap_or(0).to_string())
            .current_dir(&opts.root)
            .env("RAY_USAGE_STATS_ENABLED", "0")
            .envs(loopback_env(&opts.address))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(err));
        if shared.is_some() {
            // The workers get paths under the shared dir only, not this machine's cache.
            cmd.env_remove("PYRAMIDBENCH_CACHE");
        }
        let mut child = cmd
            .spawn()
            .map_err(|e| ray_err(&opts.address, format!("cannot start the Ray driver: {e}")))?;
        let stdin = child
            .stdin
            .take()
            .ok_or_else(|| ray_err(&opts.address, "no stdin"))?;
        let stdout = BufReader::new(
            child
                .stdout
                .take()
                .ok_or_else(|| ray_err(&opts.address, "no stdout"))?,
        );
        let mut d = Driver {
            child,
            stdin,
            stdout,
        };
        match read_msg(&mut d.stdout) {
            Some(FromDriver::Ready { slots, nodes }) => Ok(RayExecutor {
                address: opts.address,
                slots,
                nodes,
                log,
                driver: Mutex::new(Some(d)),
                shared,
            }),
            Some(FromDriver::Fatal { reason }) => {
                let _ = d.child.wait();
                Err(ray_err(&opts.address, reason))
            }
            _ => {
                let _ = d.child.kill();
                let _ = d.child.wait();
                Err(ray_err(
                    &opts.address,
                    format!("the Ray driver stopped: {}", log_tail(&log)),
                ))
            }
        }
    }

    pub fn address(&self) -> &str {
        &self.address
    }

    /// Ray nodes alive when the executor connected.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// The shared dir units' files go through, if any.
    pub fn shared(&self) -> Option<&SharedDir> {
        self.shared.as_ref().map(|(s, _)| s)
    }
}

/// A unit's payload as a node sees it (paths under the shared dir) and the paths it names.
fn to_nodes(
    shared: Option<&SharedDir>,
    units: &[Unit],
) -> (Vec<serde_json::Value>, Vec<BTreeSet<Named>>) {
    units
        .iter()
        .map(|u| {
            let mut named = BTreeSet::new();
            let payload = match shared {
                Some(s) => s.to_shared(&u.payload, &mut named),
                None => u.payload.clone(),
            };
            (payload, named)
        })
        .unzip()
}

/// For a loopback address, the setting that keeps Ray's driver on loopback: without it Ray
/// replaces 127.0.0.1 by the machine's outward IP (found by routing towards a public address).
fn loopback_env(address: &str) -> Vec<(&'static str, &'static str)> {
    if is_loopback(address) {
        vec![("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")]
    } else {
        Vec::new()
    }
}

/// Whether `host:port` names this machine's loopback interface.
pub fn is_loopback(address: &str) -> bool {
    let host = address.rsplit_once(':').map(|(h, _)| h).unwrap_or(address);
    let host = host.trim_start_matches('[').trim_end_matches(']');
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

fn read_msg(r: &mut BufReader<ChildStdout>) -> Option<FromDriver> {
    crate::workers::read_json_line(r)
}

impl Executor for RayExecutor {
    fn parallelism(&self) -> usize {
        self.slots
    }

    fn describe(&self) -> String {
        format!(
            "Ray at {}: {} slots on {} nodes",
            self.address, self.slots, self.nodes
        )
    }

    fn execute(
        &self,
        units: Vec<Unit>,
        on_outcome: &mut dyn FnMut(usize, UnitResult<serde_json::Value>),
    ) -> Result<()> {
        if units.is_empty() {
            return Ok(());
        }
        let mut guard = self
            .driver
            .lock()
            .map_err(|_| ray_err(&self.address, "driver lock poisoned"))?;
        let d = guard
            .as_mut()
            .ok_or_else(|| ray_err(&self.address, "the Ray driver has stopped"))?;
        let stopped = |what: String| ray_err(&self.address, what);
        let mut send = |m: &ToDriver| -> Result<()> {
            let line = serde_json::to_string(m).map_err(|e| stopped(e.to_string()))?;
            writeln!(d.stdin, "{line}").map_err(|e| {
                stopped(format!(
                    "the Ray driver stopped ({e}): {}",
                    log_tail(&self.log)
                ))
            })
        };
        let shared = self.shared();
        let (payloads, mut named) = to_nodes(shared, &units);
        let sync_err = |e: BenchError| {
            ray_err(
                &self.address,
                format!("{}: {e}", crate::cluster_share::FLAG),
            )
        };
        let mut staged = match shared {
            Some(s) => s.stage_in(named.iter().flatten()).map_err(sync_err)?,
            None => Staged::default(),
        };
        for (i, (u, payload)) in units.iter().zip(&payloads).enumerate() {
            send(&ToDriver::Run {
                id: i as u64,
                kind: &u.kind,
                payload,
            })?;
        }
        send(&ToDriver::Go)?;
        d.stdin
            .flush()
            .map_err(|e| stopped(format!("the Ray driver stopped ({e})")))?;
        let mut seen = vec![false; units.len()];
        loop {
            // Err: the driver cannot go on (it is stopped, and the batch with it).
            let step: Result<()> = match read_msg(&mut d.stdout) {
                Some(FromDriver::Done { id, output }) => match fresh(&mut seen, id) {
                    None => Ok(()),
                    Some(i) => match shared {
                        None => Ok(Some(output)),
                        Some(s) => bring_back(s, &mut named[i], &mut staged, Some(output))
                            .map_err(sync_err),
                    }
                    .map(|output| on_outcome(i, Ok(output.unwrap_or_default()))),
                },
                Some(FromDriver::Failed { id, reason }) => match fresh(&mut seen, id) {
                    None => Ok(()),
                    Some(i) => match shared {
                        None => Ok(None),
                        Some(s) => {
                            bring_back(s, &mut named[i], &mut staged, None).map_err(sync_err)
                        }
                    }
                    .map(|_| on_outcome(i, Err(reason))),
                },
                // Once more, all together: a folder several units wrote into (the corpus, the
                // quality cache) may have been copied back while one was still writing.
                Some(FromDriver::BatchDone) => match shared {
                    None => return Ok(()),
                    Some(s) => match s.stage_out(named.iter().flatten(), &mut staged) {
                        Ok(()) => return Ok(()),
                        Err(e) => Err(sync_err(e)),
                    },
                },
                Some(FromDriver::Fatal { reason }) => return Err(stopped(reason)),
                Some(FromDriver::Ready { .. }) | None => Err(ray_err(
                    &self.address,
                    format!("the Ray driver stopped: {}", log_tail(&self.log)),
                )),
            };
            if let Err(e) = step {
                let _ = d.child.kill();
                let _ = d.child.wait();
                *guard = None;
                return Err(e);
            }
        }
    }
}

/// What a unit wrote under the shared dir, copied back before its outcome is handed on; the
/// outcome's paths are the local ones again.
fn bring_back(
    s: &SharedDir,
    named: &mut BTreeSet<Named>,
    staged: &mut Staged,
    output: Option<serde_json::Value>,
) -> Result<Option<serde_json::Value>> {
    let output = output.map(|o| s.to_local(&o, named));
    s.stage_out(named.iter(), staged)?;
    Ok(output)
}

/// The index of a unit's first outcome; `None` for an unknown id or a second outcome.
fn fresh(seen: &mut [bool], id: u64) -> Option<usize> {
    let i = usize::try_from(id).ok()?;
    let slot = seen.get_mut(i)?;
    if *slot {
        return None;
    }
    *slot = true;
    Some(i)
}

impl Drop for RayExecutor {
    fn drop(&mut self) {
        let taken = match self.driver.lock() {
            Ok(mut g) => g.take(),
            Err(p) => p.into_inner().take(),
        };
        if let Some(mut d) = taken {
            if let Ok(l) = serde_json::to_string(&ToDriver::Shutdown) {
                let _ = writeln!(d.stdin, "{l}");
                let _ = d.stdin.flush();
            }
            drop(d.stdin);
            let _ = d.child.wait();
        }
    }
}

/// A Ray cluster on this machine, on loopback only (`python -m cluster.local`: a head and
/// `nodes - 1` more nodes, `cpus` CPUs each, no dashboard, no usage stats, session files in a
/// private temporary folder). Stopped, its own processes only, when dropped.
pub struct LocalCluster {
    child: Child,
    address: String,
    tmp: PathBuf,
    raylets: Vec<i32>,
}

impl LocalCluster {
    pub fn start(root: &Path, nodes: usize, cpus: usize) -> Result<LocalCluster> {
        let python = crate::paths::venv_python(root)?;
        // Short: Ray's socket paths live under it and must stay below 107 bytes.
        static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let tmp = PathBuf::from(format!("/tmp/rc{}-{n}", std::process::id()));
        std::fs::create_dir_all(&tmp).map_err(|e| BenchError::io(&tmp, e))?;
        let fail = |r: String| ray_err("127.0.0.1 (local cluster)", r);
        let mut child = Command::new(python)
            .args(["-m", "cluster.local", "--nodes", &nodes.to_string()])
            .args(["--cpus-per-node", &cpus.to_string(), "--temp-dir"])
            .arg(&tmp)
            .current_dir(root)
            .env("RAY_USAGE_STATS_ENABLED", "0")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| fail(format!("cannot start cluster.local: {e}")))?;
        let mut line = String::new();
        let stdout = child
            .stdout
            .take()
            .ok_or_else(|| fail("no stdout".into()))?;
        let _ = BufReader::new(stdout).read_line(&mut line);
        let v = serde_json::from_str::<serde_json::Value>(&line).ok();
        let address = v
            .as_ref()
            .and_then(|v| v["address"].as_str().map(str::to_string));
        let raylets = v
            .as_ref()
            .and_then(|v| v["raylets"].as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|p| p.as_i64().and_then(|p| i32::try_from(p).ok()))
                    .collect()
            })
            .unwrap_or_default();
        match address {
            Some(address) if is_loopback(&address) => Ok(LocalCluster {
                child,
                address,
                tmp,
                raylets,
            }),
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                let _ = std::fs::remove_dir_all(&tmp);
                Err(fail(format!(
                    "cluster.local did not start: {:?}",
                    line.trim()
                )))
            }
        }
    }

    pub fn address(&self) -> &str {
        &self.address
    }

    /// The raylet process of each node, the head's first (what the fault tests kill).
    pub fn raylet_pids(&self) -> &[i32] {
        &self.raylets
    }
}

impl Drop for LocalCluster {
    fn drop(&mut self) {
        drop(self.child.stdin.take());
        let t = std::time::Instant::now();
        let mut stopped = false;
        while t.elapsed() < Duration::from_secs(60) {
            if let Ok(Some(_)) = self.child.try_wait() {
                stopped = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        if !stopped {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        let _ = std::fs::remove_dir_all(&self.tmp);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_unit_gets_one_outcome_and_unknown_ids_none() {
        let mut seen = vec![false; 3];
        assert_eq!(fresh(&mut seen, 1), Some(1));
        assert_eq!(fresh(&mut seen, 1), None, "a second outcome is dropped");
        assert_eq!(fresh(&mut seen, 3), None, "out of range");
        assert_eq!(fresh(&mut seen, 0), Some(0));
    }

    #[test]
    fn the_run_line_is_the_worker_protocols_request() {
        // The actors forward it to `bench worker` unchanged, so it must parse as a Request.
        let payload = serde_json::json!({"hold_ms": 1, "crash": false});
        let line = serde_json::to_string(&ToDriver::Run {
            id: 7,
            kind: "probe",
            payload: &payload,
        })
        .unwrap();
        match serde_json::from_str::<crate::workers::Request>(&line).unwrap() {
            crate::workers::Request::Run { id, kind, payload } => {
                assert_eq!((id, kind.as_str()), (7, "probe"));
                assert_eq!(payload["hold_ms"], 1);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(serde_json::to_string(&ToDriver::Go).unwrap(), "\"go\"");
        assert_eq!(
            serde_json::to_string(&ToDriver::Shutdown).unwrap(),
            serde_json::to_string(&crate::workers::Request::Shutdown).unwrap()
        );
        let m: FromDriver = serde_json::from_str("\"batch_done\"").unwrap();
        assert!(matches!(m, FromDriver::BatchDone));
    }

    #[test]
    fn loopback_addresses_are_recognised() {
        assert!(is_loopback("127.0.0.1:6379") && is_loopback("127.3.2.1:1"));
        assert!(is_loopback("localhost:6379") && is_loopback("[::1]:6379"));
        assert!(!is_loopback("10.0.0.5:6379") && !is_loopback("head.example:6379"));
    }

    #[test]
    fn nothing_listening_is_refused_naming_the_address() {
        // A port just released by this process: nothing listens there.
        let port = {
            let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
            l.local_addr().unwrap().port()
        };
        let addr = format!("127.0.0.1:{port}");
        let e = check_address(&addr).unwrap_err().to_string();
        assert!(e.contains(&addr) && e.contains("nothing listening"), "{e}");
        let e = check_address("ray://127.0.0.1:10001")
            .unwrap_err()
            .to_string();
        assert!(e.contains("ray://127.0.0.1:10001"), "{e}");
        let e = check_address("no-port").unwrap_err().to_string();
        assert!(e.contains("no-port"), "{e}");
    }
}
