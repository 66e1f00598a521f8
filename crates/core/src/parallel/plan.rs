//! Who does what in one step, computed identically on every rank from the
//! grains' windows and owners: the candidate pairs, their colours, and which
//! ranks exchange with which.

use crate::grid::Window;

/// The step's division of contact work between ranks.
#[derive(Debug, Clone)]
pub struct Plan {
    pub rank: usize,
    /// Every grain's window this step.
    pub windows: Vec<Window>,
    /// Owner rank of each grain.
    pub owner: Vec<usize>,
    /// Candidate grain pairs (α < β, windows overlapping), sorted.
    pub pairs: Vec<(usize, usize)>,
    /// Owners of α of the candidate pairs whose β this rank owns (β-side
    /// data goes to them), and owners of β of the pairs whose α it owns
    /// (β-side data comes from them; α-side data flows the other way).
    pub to_alpha_owners: Vec<usize>,
    pub from_beta_owners: Vec<usize>,
    /// Colour of each candidate pair with contact nodes (`usize::MAX`
    /// without): pairs of one colour share no grain, so their contact
    /// updates commute (greedy edge colouring in pair order). Grain–wall
    /// pairs come after all colours, in phase `colours`. Set by `activate`.
    pub colour: Vec<usize>,
    pub colours: usize,
    /// Ranks holding compliance rows of each grain: the owners of the pairs
    /// with contact nodes that act on it (a grain's wall pairs are its owner's).
    pub holders: Vec<Vec<usize>>,
    /// Per phase (colours, then walls): ranks to send force increments to,
    /// and ranks to receive them from.
    pub phases: Vec<(Vec<usize>, Vec<usize>)>,
}

impl Plan {
    /// `windows[g]` is grain g's window (empty for a grain without points).
    pub fn new(windows: &[Window], owner: Vec<usize>, rank: usize) -> Plan {
        let pairs = candidate_pairs(windows);
        let (mut to_alpha_owners, mut from_beta_owners) = (Vec::new(), Vec::new());
        for &(a, b) in &pairs {
            let (oa, ob) = (owner[a], owner[b]);
            if ob == rank && oa != rank {
                to_alpha_owners.push(oa);
            }
            if oa == rank && ob != rank {
                from_beta_owners.push(ob);
            }
        }
        sorted(&mut to_alpha_owners);
        sorted(&mut from_beta_owners);
        Plan {
            rank,
            windows: windows.to_vec(),
            owner,
            pairs,
            to_alpha_owners,
            from_beta_owners,
            colour: Vec::new(),
            colours: 0,
            holders: Vec::new(),
            phases: Vec::new(),
        }
    }

    /// Colours and exchange phases of the pairs that have contact nodes:
    /// `active` (candidate pair indices) and the grains in contact with a
    /// wall, gathered from every rank.
    pub fn activate(&mut self, active: &[usize], wall_grains: &[usize]) {
        let (owner, rank) = (&self.owner, self.rank);
        (self.colour, self.colours) = edge_colouring(&self.pairs, active, owner.len());
        let mut holders: Vec<Vec<usize>> = vec![Vec::new(); owner.len()];
        for &k in active {
            let (a, b) = self.pairs[k];
            holders[a].push(owner[a]);
            holders[b].push(owner[a]);
        }
        for &g in wall_grains {
            holders[g].push(owner[g]);
        }
        holders.iter_mut().for_each(sorted);
        let mut phases: Vec<(Vec<usize>, Vec<usize>)> = vec![(Vec::new(), Vec::new()); self.colours + 1];
        let mut reach = |phase: usize, from: usize, grains: &[usize]| {
            let reached = grains.iter().flat_map(|&g| holders[g].iter().copied());
            if from == rank {
                phases[phase].0.extend(reached.filter(|&r| r != rank));
            } else if reached.into_iter().any(|r| r == rank) {
                phases[phase].1.push(from);
            }
        };
        for &k in active {
            let (a, b) = self.pairs[k];
            reach(self.colour[k], owner[a], &[a, b]);
        }
        for &g in wall_grains {
            reach(self.colours, owner[g], &[g]);
        }
        for (send, recv) in phases.iter_mut() {
            sorted(send);
            sorted(recv);
        }
        (self.holders, self.phases) = (holders, phases);
    }

    pub fn owns(&self, grain: usize) -> bool {
        self.owner[grain] == self.rank
    }

    /// Index of candidate pair (a, b), a < b.
    pub fn pair_index(&self, a: usize, b: usize) -> Option<usize> {
        self.pairs.binary_search(&(a, b)).ok()
    }
}

fn sorted(v: &mut Vec<usize>) {
    v.sort_unstable();
    v.dedup();
}

/// Pairs (α, β), α < β, whose windows overlap (sort and sweep along x), sorted.
fn candidate_pairs(windows: &[Window]) -> Vec<(usize, usize)> {
    let mut order: Vec<usize> = (0..windows.len()).filter(|&g| !windows[g].is_empty()).collect();
    order.sort_by_key(|&g| (windows[g].lower[0], g));
    let mut pairs = Vec::new();
    for (k, &a) in order.iter().enumerate() {
        let wa = windows[a];
        let a_end = wa.lower[0] + wa.shape[0] as i64;
        for &b in &order[k + 1..] {
            let wb = windows[b];
            if wb.lower[0] >= a_end {
                break;
            }
            let overlap_y =
                wa.lower[1] < wb.lower[1] + wb.shape[1] as i64 && wb.lower[1] < wa.lower[1] + wa.shape[1] as i64;
            if overlap_y {
                pairs.push((a.min(b), a.max(b)));
            }
        }
    }
    pairs.sort_unstable();
    pairs
}

/// Greedy edge colouring of the `active` pairs in pair order: each takes
/// the lowest colour unused by the earlier pairs of its two grains.
/// Returns (colour per pair, `usize::MAX` for the others; colour count).
fn edge_colouring(pairs: &[(usize, usize)], active: &[usize], grains: usize) -> (Vec<usize>, usize) {
    let mut used: Vec<Vec<usize>> = vec![Vec::new(); grains];
    let mut colour = vec![usize::MAX; pairs.len()];
    let mut count = 0;
    let mut active = active.to_vec();
    active.sort_unstable();
    for k in active {
        let (a, b) = pairs[k];
        let c = (0..).find(|c| !used[a].contains(c) && !used[b].contains(c)).expect("a free colour");
        used[a].push(c);
        used[b].push(c);
        count = count.max(c + 1);
        colour[k] = c;
    }
    (colour, count)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window(x: i64, y: i64) -> Window {
        Window { lower: [x, y], shape: [4, 4] }
    }

    /// A row of four overlapping windows: pairs (0,1), (1,2), (2,3) alternate
    /// two colours; owners 0,1,0,1 make every pair straddle the two ranks.
    #[test]
    fn row_of_windows() {
        let windows = [window(0, 0), window(3, 0), window(6, 0), window(9, 0)];
        let mut plan = Plan::new(&windows, vec![0, 1, 0, 1], 0);
        assert_eq!(plan.pairs, vec![(0, 1), (1, 2), (2, 3)]);
        plan.activate(&[0, 1, 2], &[]);
        assert_eq!((plan.colour.clone(), plan.colours), (vec![0, 1, 0], 2));
        assert_eq!(plan.to_alpha_owners, vec![1]);
        assert_eq!(plan.from_beta_owners, vec![1]);
        // Rank 0 owns (0,1) and (2,3) (colour 0); rank 1 owns (1,2) (colour 1).
        assert_eq!(plan.phases[0], (vec![1], vec![]));
        assert_eq!(plan.phases[1], (vec![], vec![1]));
        let mut other = Plan::new(&windows, vec![0, 1, 0, 1], 1);
        other.activate(&[0, 1, 2], &[]);
        assert_eq!(other.phases[0], (vec![], vec![0]));
        assert_eq!(other.phases[1], (vec![0], vec![]));
        // Without contacts at (1, 2) the others share one colour and no rank
        // holds rows of another's grains beyond those pairs.
        let mut sparse = Plan::new(&windows, vec![0, 1, 0, 1], 0);
        sparse.activate(&[0, 2], &[]);
        assert_eq!((sparse.colour.clone(), sparse.colours), (vec![0, usize::MAX, 0], 1));
    }
}
