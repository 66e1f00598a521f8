//! Results do not depend on how the grains are split between ranks: a stack
//! of disks under a moving wall, with friction, stepped by 1 rank and by 2
//! and 3 ranks talking through in-process channels, must agree bit for bit
//! (fixed contact order, colour-ordered Gauss–Seidel, exact reductions).

mod common;

use std::sync::mpsc::{channel, Receiver, Sender};

use common::hex_stack;
use softgrain_core::contact::{Body, ContactNode, Detection};
use softgrain_core::error::SolverError;
use softgrain_core::parallel::Comm;
use softgrain_core::step::{Model, StepParams, StepReport};

/// One rank of an in-process run: a channel to and from every other rank.
struct ThreadComm {
    rank: usize,
    to: Vec<Sender<Vec<u8>>>,
    from: Vec<Receiver<Vec<u8>>>,
}

fn comms(n: usize) -> Vec<ThreadComm> {
    let mut senders: Vec<Vec<Option<Sender<Vec<u8>>>>> = (0..n).map(|_| (0..n).map(|_| None).collect()).collect();
    let mut receivers: Vec<Vec<Option<Receiver<Vec<u8>>>>> = (0..n).map(|_| (0..n).map(|_| None).collect()).collect();
    for a in 0..n {
        for b in 0..n {
            let (s, r) = channel();
            senders[a][b] = Some(s);
            receivers[b][a] = Some(r);
        }
    }
    (0..n)
        .map(|rank| ThreadComm {
            rank,
            to: senders[rank].iter_mut().map(|s| s.take().unwrap()).collect(),
            from: receivers[rank].iter_mut().map(|r| r.take().unwrap()).collect(),
        })
        .collect()
}

impl Comm for ThreadComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.to.len()
    }

    fn exchange(
        &mut self,
        send_to: &[usize],
        payloads: Vec<Vec<u8>>,
        recv_from: &[usize],
    ) -> Result<Vec<Vec<u8>>, SolverError> {
        for (&r, p) in send_to.iter().zip(payloads) {
            assert_ne!(r, self.rank);
            self.to[r].send(p).unwrap();
        }
        Ok(recv_from.iter().map(|&r| self.from[r].recv().unwrap()).collect())
    }

    fn allgather(&mut self, payload: Vec<u8>) -> Result<Vec<Vec<u8>>, SolverError> {
        for r in (0..self.size()).filter(|&r| r != self.rank) {
            self.to[r].send(payload.clone()).unwrap();
        }
        Ok((0..self.size())
            .map(|r| if r == self.rank { payload.clone() } else { self.from[r].recv().unwrap() })
            .collect())
    }
}

/// 3 rows of 4 disks (D = 3 mm, h = D/8) in a box whose top wall comes down
/// at 2 m/s; Coulomb 0.3 between grains and on the walls. The wall reaches
/// the top row in the middle of its 301st step: reaching the disks' surfaces
/// exactly at the end of one (headroom 0.6 mm, 2 µm a step), it ties their
/// Signorini condition at zero force, where nothing else loads the grains and
/// the contact iteration's relative change of forces of 1e-10 N does not
/// settle (a run retries such a step at Δt/2).
fn stack() -> Model {
    hex_stack(3, 4, 3e-3, 8.0, 0.3, 0.2 * 3e-3 + 1e-6)
}

const STEPS: usize = 400;

/// Reports without timings, and the final model, of `ranks` ranks at θ = `theta`.
fn run(ranks: usize, (detection, theta): (Detection, f64), steps: usize) -> (Vec<StepReport>, Vec<Model>) {
    let params = StepParams { detection, theta, ..StepParams::with_dt(1e-6) };
    let handles: Vec<_> = comms(ranks)
        .into_iter()
        .map(|mut comm| {
            std::thread::spawn(move || {
                let mut model = stack();
                if ranks > 1 {
                    let owner = (0..model.grains.len()).map(|g| g % ranks).collect();
                    model.set_partition(owner, comm.rank).unwrap();
                }
                let mut cache = Vec::new();
                let reports: Vec<StepReport> = (0..steps)
                    .map(|step| {
                        let mut r = model
                            .step_on(&params, &mut cache, &mut comm)
                            .unwrap_or_else(|e| panic!("step {step}: {e}"));
                        r.timings = Default::default();
                        r.contact_seconds = 0.0;
                        r.comm_seconds = 0.0;
                        r
                    })
                    .collect();
                (reports, model)
            })
        })
        .collect();
    let results: Vec<(Vec<StepReport>, Model)> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    let reports = results[0].0.clone();
    for (r, _) in &results {
        assert_eq!(r, &reports, "every rank reports the same step");
    }
    (reports, results.into_iter().map(|(_, m)| m).collect())
}

#[test]
fn two_and_three_ranks_match_one_bit_for_bit() {
    ranks_match_one((Detection::Gap, 1.0), STEPS);
}

/// The same with contacts at material points: a pair's point contacts carry
/// both grains' weights (each at the rim of its own point), and β's owner
/// computes β's velocities and compliance rows from them; the run exercises
/// contacts keyed by points of β, whose grain α's owner does not hold.
#[test]
fn two_and_three_ranks_match_one_bit_for_bit_with_point_contacts() {
    ranks_match_one((Detection::Point, 1.0), STEPS);
}

/// The same in the θ-method (`StepParams::theta`), whose grains also carry
/// their internal forces at t_n.
#[test]
fn two_and_three_ranks_match_one_bit_for_bit_in_the_theta_method() {
    ranks_match_one((Detection::Point, 0.6), STEPS);
}

fn ranks_match_one(case: (Detection, f64), steps: usize) {
    let detection = case.0;
    let (serial_reports, serial) = run(1, case, steps);
    let serial = &serial[0];
    let grain_contacts: usize = serial_reports.iter().map(|r| r.grain_contacts).sum();
    assert!(
        grain_contacts > 0 && serial.contacts.iter().any(|c| c.f_t != 0.0),
        "the run exercises friction between grains"
    );
    if detection == Detection::Point {
        let of_beta = |c: &ContactNode| matches!((c.beta, c.point), (Body::Grain(b), Some(p)) if p.grain == b);
        assert!(serial.contacts.iter().any(of_beta), "a pair is held at a point of β");
    }
    for ranks in [2, 3] {
        let (reports, parts) = run(ranks, case, steps);
        assert_eq!(reports, serial_reports, "{ranks} ranks: step reports");
        for (g, grain) in serial.grains.iter().enumerate() {
            assert_eq!(&parts[g % ranks].grains[g], grain, "{ranks} ranks: grain {g}");
        }
        let mut contacts: Vec<_> = parts
            .iter()
            .enumerate()
            .flat_map(|(r, m)| m.contacts.iter().filter(move |c| c.alpha % ranks == r).cloned())
            .collect();
        contacts.sort_by_key(|c| c.key());
        assert_eq!(contacts, serial.contacts, "{ranks} ranks: contact network");
        assert!(contacts.iter().any(|c| matches!(c.beta, Body::Grain(b) if b % ranks != c.alpha % ranks)));
    }
}
