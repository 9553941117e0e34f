//! The ensemble across the ranks of an MPI job (`mpirun -np N debrisflow ensemble SPEC
//! --mpi`), through the `mpi` crate over the system's MPI library.
//!
//! Rank 0 hands the members out one at a time, in member order, to whichever rank asks
//! first, and runs members itself on a second thread while it does; every other rank
//! asks for a member, runs it, and asks again with the result of the last one, until
//! rank 0 answers that none is left. Only the main thread of each process calls MPI
//! (`MPI_THREAD_FUNNELED`). The members write their directories themselves, so `OUT`
//! must be on a file system every rank sees; rank 0 aggregates from those directories,
//! in member order, exactly as a run over threads does.
//!
//! Messages (bytes): a request from a worker holds the result of its last member
//! ([`encode`]; empty on its first request); the answer is a member index as `u64`,
//! `u64::MAX` for "none left".

use super::{Executor, Member, MemberStatus, Threads};
use crate::error::{InputError, Result};
use mpi::point_to_point::MatchedReceiveVec;
use mpi::traits::*;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

const TAG_ASK: i32 = 1;
const TAG_WORK: i32 = 2;
const NONE_LEFT: u64 = u64::MAX;

/// Runs the ensemble on the ranks of this MPI job; `None` on every rank but 0.
pub fn run(
    spec: &super::spec::Spec,
    out: &Path,
    stop: &AtomicBool,
) -> Result<Option<super::EnsembleSummary>> {
    let Some((universe, _)) = mpi::initialize_with_threading(mpi::Threading::Funneled) else {
        return Err(InputError::file(
            Path::new("--mpi"),
            "MPI could not be initialised (is this process started by mpirun?)",
        ));
    };
    let world = universe.world();
    super::run(spec, out, &Ranks { world: &world }, stop)
}

struct Ranks<'w> {
    world: &'w mpi::topology::SimpleCommunicator,
}

impl Executor for Ranks<'_> {
    fn run_all(
        &self,
        n: usize,
        f: &(dyn Fn(usize) -> Member + Sync),
    ) -> Result<Option<Vec<Member>>> {
        let (size, rank) = (self.world.size(), self.world.rank());
        if size == 1 {
            return Threads(1).run_all(n, f);
        }
        if rank != 0 {
            let root = self.world.process_at_rank(0);
            let mut last = Vec::new();
            loop {
                root.send_with_tag(&last[..], TAG_ASK);
                let (k, _) = root.receive_with_tag::<u64>(TAG_WORK);
                if k == NONE_LEFT {
                    return Ok(None);
                }
                last = encode(&f(k as usize));
            }
        }
        let next = AtomicUsize::new(0);
        let mut got: Vec<Member> = Vec::with_capacity(n);
        std::thread::scope(|s| {
            let (tx, rx) = std::sync::mpsc::channel::<Member>();
            let next = &next;
            s.spawn(move || loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                if k >= n || tx.send(f(k)).is_err() {
                    break;
                }
            });
            let mut workers = size - 1;
            while workers > 0 {
                match self
                    .world
                    .any_process()
                    .immediate_matched_probe_with_tag(TAG_ASK)
                {
                    Some(probed) => {
                        let (bytes, status) = probed.matched_receive_vec::<u8>();
                        if let Some(m) = decode(&bytes) {
                            got.push(m);
                        }
                        let k = next.fetch_add(1, Ordering::SeqCst);
                        let answer = if k < n {
                            k as u64
                        } else {
                            workers -= 1;
                            NONE_LEFT
                        };
                        self.world
                            .process_at_rank(status.source_rank())
                            .send_with_tag(&answer, TAG_WORK);
                    }
                    None => std::thread::sleep(Duration::from_millis(2)),
                }
                got.extend(rx.try_iter());
            }
            // The local thread's last members, once it has ended.
            got.extend(rx.iter());
        });
        got.sort_by_key(|m| m.index);
        Ok(Some(got))
    }
}

/// A member's result as bytes: index, inputs, status and error, digest, volume error,
/// wall time.
fn encode(m: &Member) -> Vec<u8> {
    let mut b = Vec::new();
    let u64s = |b: &mut Vec<u8>, v: u64| b.extend_from_slice(&v.to_le_bytes());
    let text = |b: &mut Vec<u8>, s: &str| {
        u64s(b, s.len() as u64);
        b.extend_from_slice(s.as_bytes());
    };
    u64s(&mut b, m.index as u64);
    u64s(&mut b, m.values.len() as u64);
    for v in &m.values {
        u64s(&mut b, v.to_bits());
    }
    let (code, err) = match &m.status {
        MemberStatus::Done => (0, ""),
        MemberStatus::Failed(e) => (1, e.as_str()),
        MemberStatus::Interrupted => (2, ""),
    };
    u64s(&mut b, code);
    text(&mut b, err);
    text(&mut b, &m.digest);
    u64s(&mut b, m.volume_error.to_bits());
    u64s(&mut b, m.wall_s.to_bits());
    b
}

/// Reads what [`encode`] wrote (`None` for the empty first request or a short message).
fn decode(b: &[u8]) -> Option<Member> {
    let mut at = 0usize;
    let mut u64s = || -> Option<u64> {
        let w = b.get(at..at + 8)?;
        at += 8;
        Some(u64::from_le_bytes(w.try_into().ok()?))
    };
    let index = u64s()? as usize;
    let nv = u64s()? as usize;
    if nv > b.len() / 8 {
        return None;
    }
    let values = (0..nv)
        .map(|_| u64s().map(f64::from_bits))
        .collect::<Option<Vec<_>>>()?;
    let code = u64s()?;
    let text = |at: &mut usize| -> Option<String> {
        let w = b.get(*at..*at + 8)?;
        let n = u64::from_le_bytes(w.try_into().ok()?) as usize;
        let s = b.get(*at + 8..(*at + 8).checked_add(n)?)?;
        *at += 8 + n;
        String::from_utf8(s.to_vec()).ok()
    };
    let mut at2 = 8 * (3 + nv);
    let err = text(&mut at2)?;
    let digest = text(&mut at2)?;
    let tail = b.get(at2..at2 + 16)?;
    let volume_error = f64::from_bits(u64::from_le_bytes(tail[..8].try_into().ok()?));
    let wall_s = f64::from_bits(u64::from_le_bytes(tail[8..].try_into().ok()?));
    let status = match code {
        0 => MemberStatus::Done,
        1 => MemberStatus::Failed(err),
        _ => MemberStatus::Interrupted,
    };
    Some(Member {
        index,
        values,
        status,
        digest,
        volume_error,
        runout_m: f64::NAN,
        wall_s,
    })
}
