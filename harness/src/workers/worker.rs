//! The worker side: `bench worker --root DIR --index I`.
use super::protocol::{Reply, Request};
use super::{registry, WorkerContext};
use crate::errors::{BenchError, Result};
use std::io::{BufRead, Write};
use std::os::fd::FromRawFd;
use std::path::PathBuf;

/// Runs the worker loop until stdin closes or a shutdown request arrives.
pub fn worker_main(root: PathBuf, index: usize) -> Result<()> {
    // The protocol keeps the original stdout; everything else printing to fd 1 (Python, C
    // libraries) goes to stderr from now on.
    // SAFETY: plain descriptor duplication before any other thread or Python exists.
    let proto_fd = unsafe {
        let fd = libc::dup(1);
        if fd < 0 || libc::dup2(2, 1) < 0 {
            return Err(BenchError::Worker {
                worker: index,
                reason: "cannot set up the protocol pipe".into(),
            });
        }
        fd
    };
    // SAFETY: proto_fd is a fresh descriptor owned by this File from here on.
    let mut out = std::io::BufWriter::new(unsafe { std::fs::File::from_raw_fd(proto_fd) });
    let send = |out: &mut std::io::BufWriter<std::fs::File>, r: &Reply| -> Result<()> {
        let line = serde_json::to_string(r).map_err(|e| BenchError::Worker {
            worker: index,
            reason: e.to_string(),
        })?;
        writeln!(out, "{line}")
            .and_then(|_| out.flush())
            .map_err(|e| BenchError::Worker {
                worker: index,
                reason: format!("protocol pipe closed: {e}"),
            })
    };
    crate::python::start(&root)?;
    let mut ctx = WorkerContext::new(root, index);
    send(
        &mut out,
        &Reply::Ready {
            pid: std::process::id(),
        },
    )?;
    let stdin = std::io::stdin();
    for line in stdin.lock().lines() {
        let line = line.map_err(|e| BenchError::Worker {
            worker: index,
            reason: format!("reading stdin: {e}"),
        })?;
        if line.trim().is_empty() {
            continue;
        }
        let req: Request = serde_json::from_str(&line).map_err(|e| BenchError::Worker {
            worker: index,
            reason: format!("bad request: {e}"),
        })?;
        match req {
            Request::Shutdown => break,
            Request::Run { id, kind, payload } => {
                let reply = match registry::dispatch(&kind, payload, &mut ctx) {
                    Ok(output) => Reply::Done { id, output },
                    Err(reason) => Reply::Failed { id, reason },
                };
                send(&mut out, &reply)?;
            }
        }
    }
    Ok(())
}
