//! Distribution of whole grains over ranks (paper §5), without the paper's
//! rank-0 contact solver: every contact pair (α, β) is solved by the rank
//! owning α, and ranks exchange only the contact-side data of the grains
//! they share candidate pairs with. The core knows nothing of MPI: a `Comm`
//! moves bytes, and one process is `Serial`. Every exchange of a step is a
//! named function of `phases` (typed data in and out), and every type that
//! crosses ranks has its byte layout in one place, its `Wire` implementation
//! (`wire.rs`); `step.rs` and `contact` only call them.
//!
//! Results do not depend on the split: contacts are processed in a fixed
//! global order (pairs coloured so that a colour's pairs share no grain,
//! `Plan`), and every reduction of floating-point numbers is either a
//! maximum or an exact, correctly rounded sum (`ExactSum`).

mod codec;
mod exact_sum;
pub mod phases;
mod plan;
mod wire;

pub use codec::{Reader, Writer};
pub use exact_sum::ExactSum;
pub use plan::Plan;
pub use wire::{decode, Wire};

use crate::error::SolverError;

/// Point-to-point and collective byte transport between ranks.
pub trait Comm {
    /// This rank and the number of ranks.
    fn rank(&self) -> usize;
    fn size(&self) -> usize;
    /// Sends `payloads[i]` to `send_to[i]` and returns what each rank of
    /// `recv_from` sent, in that order. Ranks call it with matching lists.
    fn exchange(
        &mut self,
        send_to: &[usize],
        payloads: Vec<Vec<u8>>,
        recv_from: &[usize],
    ) -> Result<Vec<Vec<u8>>, SolverError>;
    /// Every rank's `payload`, by rank.
    fn allgather(&mut self, payload: Vec<u8>) -> Result<Vec<Vec<u8>>, SolverError>;
}

/// One process: nothing to exchange.
pub struct Serial;

impl Comm for Serial {
    fn rank(&self) -> usize {
        0
    }

    fn size(&self) -> usize {
        1
    }

    fn exchange(
        &mut self,
        send_to: &[usize],
        _: Vec<Vec<u8>>,
        recv_from: &[usize],
    ) -> Result<Vec<Vec<u8>>, SolverError> {
        assert!(send_to.is_empty() && recv_from.is_empty(), "a serial run has no other rank");
        Ok(Vec::new())
    }

    fn allgather(&mut self, payload: Vec<u8>) -> Result<Vec<Vec<u8>>, SolverError> {
        Ok(vec![payload])
    }
}

/// A `Comm` that adds up the wall time of its calls: the time a step spends
/// moving data and waiting for other ranks.
pub struct Timed<'a> {
    comm: &'a mut dyn Comm,
    pub seconds: f64,
}

impl<'a> Timed<'a> {
    pub fn new(comm: &'a mut dyn Comm) -> Timed<'a> {
        Timed { comm, seconds: 0.0 }
    }
}

impl Comm for Timed<'_> {
    fn rank(&self) -> usize {
        self.comm.rank()
    }

    fn size(&self) -> usize {
        self.comm.size()
    }

    fn exchange(
        &mut self,
        send_to: &[usize],
        payloads: Vec<Vec<u8>>,
        recv_from: &[usize],
    ) -> Result<Vec<Vec<u8>>, SolverError> {
        let start = std::time::Instant::now();
        let out = self.comm.exchange(send_to, payloads, recv_from);
        self.seconds += start.elapsed().as_secs_f64();
        out
    }

    fn allgather(&mut self, payload: Vec<u8>) -> Result<Vec<Vec<u8>>, SolverError> {
        let start = std::time::Instant::now();
        let out = self.comm.allgather(payload);
        self.seconds += start.elapsed().as_secs_f64();
        out
    }
}

/// The largest of every rank's `values`, element by element (exact, so
/// split-independent).
pub fn max_over_ranks(comm: &mut dyn Comm, values: &[f64]) -> Result<Vec<f64>, SolverError> {
    let mut w = Writer::default();
    values.iter().for_each(|&x| w.f64(x));
    let mut out = vec![f64::NEG_INFINITY; values.len()];
    for bytes in comm.allgather(w.into_bytes())? {
        let mut r = Reader::new(&bytes);
        out.iter_mut().for_each(|m| *m = m.max(r.f64()));
    }
    Ok(out)
}

/// Every rank learns whether any failed: a failing rank returns its error,
/// the others `OtherRank`; otherwise the largest of the ranks' values.
/// Called by every rank at the same point, so no rank waits on a failed one.
pub fn agree(comm: &mut dyn Comm, local: Result<f64, SolverError>) -> Result<f64, SolverError> {
    let mut w = Writer::default();
    w.f64(if local.is_ok() { 1.0 } else { 0.0 });
    w.f64(*local.as_ref().unwrap_or(&0.0));
    let (mut failed, mut largest) = (Vec::new(), f64::NEG_INFINITY);
    for (rank, bytes) in comm.allgather(w.into_bytes())?.iter().enumerate() {
        let mut r = Reader::new(bytes);
        if r.f64() == 0.0 {
            failed.push(rank);
        }
        largest = largest.max(r.f64());
    }
    match local {
        Err(e) => Err(e),
        Ok(_) if !failed.is_empty() => Err(SolverError::OtherRank { ranks: failed }),
        Ok(_) => Ok(largest),
    }
}

/// The correctly rounded sum of every rank's partial sums.
pub fn sum_over_ranks(comm: &mut dyn Comm, partial: &[ExactSum]) -> Result<Vec<f64>, SolverError> {
    let mut w = Writer::default();
    for s in partial {
        s.write(&mut w);
    }
    let mut total = vec![ExactSum::default(); partial.len()];
    for bytes in comm.allgather(w.into_bytes())? {
        for (t, s) in total.iter_mut().zip(decode::<ExactSum>(&bytes)) {
            t.merge(&s);
        }
    }
    Ok(total.iter().map(ExactSum::value).collect())
}
