//! The state a run continues from, as a checkpoint holds it: time, step count,
//! every material point's x, v, B and F, and the last step's contact nodes
//! (the next step's warm start) as `ContactRecord`s. `Model::state` takes it
//! and `Model::restore` checks it against the model and puts it back. The
//! grids, the factorisations and the partition are not part of it: a restart
//! rebuilds them, with the same results bit for bit.

use std::fmt;

use nalgebra::SMatrix;

use crate::contact::{Body, ContactNode, PointContact, Weights};
use crate::grid::{Mat2, Vec2};
use crate::material::Tensor2;
use crate::step::Model;

/// The columns of a `ContactRecord`, in order: α and its active node; β's
/// kind (`GRAIN` or `WALL`), index and active node (−1 for a wall); the
/// common-grid node (i, j); n; t; m*; μ_f; f_n; f_t; a point contact's
/// material point and its grain (α or β; −1 and −1 for a node contact; its
/// gap and weights are not kept, since the next step detects its contacts
/// again and only warm-starts their forces, and `Model::restore` puts back
/// its position from the point's) (`ContactNode`'s fields).
pub const CONTACT_FIELDS: [&str; 17] = [
    "alpha",
    "alpha_node",
    "beta_kind",
    "beta",
    "beta_node",
    "node_i",
    "node_j",
    "normal_x",
    "normal_y",
    "tangent_x",
    "tangent_y",
    "reduced_mass",
    "friction",
    "f_n",
    "f_t",
    "point",
    "point_grain",
];

/// `beta_kind` of a contact with a grain and with a wall.
const GRAIN: f64 = 0.0;
const WALL: f64 = 1.0;

/// A contact node as one row of floats, named by `CONTACT_FIELDS`: a
/// checkpoint stores the warm start as a float table. Indices are exact in
/// f64 far beyond any grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRecord(pub [f64; CONTACT_FIELDS.len()]);

impl From<&ContactNode> for ContactRecord {
    fn from(c: &ContactNode) -> ContactRecord {
        let (kind, index) = match c.beta {
            Body::Grain(b) => (GRAIN, b),
            Body::Wall(w) => (WALL, w),
        };
        ContactRecord([
            c.alpha as f64,
            c.alpha_node as f64,
            kind,
            index as f64,
            c.beta_node.map_or(-1.0, |b| b as f64),
            c.node[0] as f64,
            c.node[1] as f64,
            c.normal.x,
            c.normal.y,
            c.tangent.x,
            c.tangent.y,
            c.reduced_mass,
            c.friction,
            c.f_n,
            c.f_t,
            c.point.map_or(-1.0, |p| p.point as f64),
            c.point.map_or(-1.0, |p| p.grain as f64),
        ])
    }
}

impl ContactRecord {
    /// The records of a table of `CONTACT_FIELDS.len()` floats a row.
    pub fn rows(table: &[f64]) -> Result<Vec<ContactRecord>, StateError> {
        let rows = table.chunks_exact(CONTACT_FIELDS.len());
        if !rows.remainder().is_empty() {
            return Err(StateError::ArraySizes);
        }
        Ok(rows.map(|r| ContactRecord(r.try_into().expect("chunks_exact gives whole rows"))).collect())
    }

    /// The contact node the record holds; `row` names it in the error of a
    /// record that no contact node writes.
    fn node(&self, row: usize) -> Result<ContactNode, StateError> {
        let r = &self.0;
        let corrupt = |field: usize| StateError::CorruptContact { row, field: CONTACT_FIELDS[field], value: r[field] };
        let whole = |field: usize| (r[field].is_finite() && r[field].fract() == 0.0).then_some(r[field]);
        let index = |field: usize| whole(field).filter(|x| *x >= 0.0).map(|x| x as usize).ok_or(corrupt(field));
        let (alpha, alpha_node) = (index(0)?, index(1)?);
        let (beta, beta_node) = match r[2] {
            GRAIN => (Body::Grain(index(3)?), Some(index(4)?)),
            WALL if r[4] == -1.0 => (Body::Wall(index(3)?), None),
            WALL => return Err(corrupt(4)),
            _ => return Err(corrupt(2)),
        };
        let node = [whole(5).ok_or(corrupt(5))? as i64, whole(6).ok_or(corrupt(6))? as i64];
        if let Some(field) = (7..15).find(|&k| !r[k].is_finite()) {
            return Err(corrupt(field));
        }
        let point = match (r[15], r[16]) {
            (-1.0, -1.0) => None,
            (-1.0, _) => return Err(corrupt(16)),
            _ => {
                let (point, grain) = (index(15)?, index(16)?);
                if grain != alpha && Some(grain) != beta_grain(beta) {
                    return Err(corrupt(16));
                }
                let (x, alpha, beta) = (Vec2::zeros(), Weights::NONE, Weights::NONE);
                Some(PointContact { grain, point, gap: 0.0, recovery: 0.0, x, alpha, beta })
            }
        };
        Ok(ContactNode {
            alpha,
            alpha_node,
            beta,
            beta_node,
            node,
            normal: Vec2::new(r[7], r[8]),
            tangent: Vec2::new(r[9], r[10]),
            reduced_mass: r[11],
            friction: r[12],
            f_n: r[13],
            f_t: r[14],
            point,
        })
    }
}

/// β's index if it is a grain.
fn beta_grain(beta: Body) -> Option<usize> {
    match beta {
        Body::Grain(b) => Some(b),
        Body::Wall(_) => None,
    }
}

/// A model's state as flat float arrays, grain by grain and point by point
/// (under MPI, a rank's part: other ranks' grains hold no points, and the
/// contacts are those of the pairs whose α the rank owns).
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Time (s) and steps done.
    pub time: f64,
    pub step: u64,
    /// Material points of each grain: how the point arrays split.
    pub points_per_grain: Vec<usize>,
    /// Positions x_p (m) and velocities v_p (m/s), 2 floats a point.
    pub x: Vec<f64>,
    pub v: Vec<f64>,
    /// Affine velocities B_p (m²/s), row-major 2×2, 4 floats a point.
    pub b: Vec<f64>,
    /// Deformation gradients F_p, row-major 3×3, 9 floats a point.
    pub f: Vec<f64>,
    /// The last step's contact nodes, in key order.
    pub contacts: Vec<ContactRecord>,
}

/// Why a state cannot be restored onto a model.
#[derive(Debug, Clone, PartialEq)]
pub enum StateError {
    /// The state's grains, or their points, are not the model's.
    PointCounts { state: Vec<usize>, model: Vec<usize> },
    /// A point array or the contact table does not have the length its counts say.
    ArraySizes,
    /// Contact record `row` holds in `field` a value no contact node writes.
    CorruptContact { row: usize, field: &'static str, value: f64 },
    /// Contact record `row` names a grain, a wall or a point the model does not have.
    UnknownBody { row: usize },
}

impl fmt::Display for StateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let grains = |counts: &[usize]| (counts.len(), counts.iter().sum::<usize>());
        match self {
            StateError::PointCounts { state, model } => {
                let ((sg, sp), (mg, mp)) = (grains(state), grains(model));
                write!(
                    f,
                    "the checkpoint holds {sg} grains ({sp} points) but the scenario builds {mg} grains ({mp} points)"
                )
            }
            StateError::ArraySizes => write!(f, "the checkpoint's arrays do not match its point and contact counts"),
            StateError::CorruptContact { row, field, value } => {
                write!(f, "corrupt contact record: row {row} has {field} = {value}")
            }
            StateError::UnknownBody { row } => write!(
                f,
                "the checkpoint's contacts name grains, walls or points the scenario does not have (contact record row {row})"
            ),
        }
    }
}

impl std::error::Error for StateError {}

/// Floats a point in `State::x`, `v`, `b` and `f`.
const POINT_FLOATS: [usize; 4] = [2, 2, 4, 9];

/// The entries of a square matrix row by row (`from_row_slice` reads them back).
fn row_major<const N: usize>(m: &SMatrix<f64, N, N>) -> impl Iterator<Item = f64> + '_ {
    (0..N).flat_map(move |i| (0..N).map(move |j| m[(i, j)]))
}

impl Model {
    /// This rank's state (`State`); `restore` puts it back.
    pub fn state(&self) -> State {
        let points = || self.grains.iter().map(|g| &g.points);
        State {
            time: self.time,
            step: self.step,
            points_per_grain: points().map(|p| p.len()).collect(),
            x: points().flat_map(|p| p.x.iter().flat_map(|x| [x.x, x.y])).collect(),
            v: points().flat_map(|p| p.v.iter().flat_map(|v| [v.x, v.y])).collect(),
            b: points().flat_map(|p| p.b.iter().flat_map(row_major)).collect(),
            f: points().flat_map(|p| p.f.iter().flat_map(row_major)).collect(),
            contacts: self.own_contacts().map(ContactRecord::from).collect(),
        }
    }

    /// Puts `state` back onto a model built as the one that took it (the
    /// same grains, points and walls), once every part of it is checked:
    /// a state refused leaves the model unchanged.
    pub fn restore(&mut self, state: &State) -> Result<(), StateError> {
        let counts: Vec<usize> = self.grains.iter().map(|g| g.points.len()).collect();
        if state.points_per_grain != counts {
            return Err(StateError::PointCounts { state: state.points_per_grain.clone(), model: counts });
        }
        let n: usize = counts.iter().sum();
        let arrays = [&state.x, &state.v, &state.b, &state.f];
        if arrays.iter().zip(POINT_FLOATS).any(|(a, k)| a.len() != k * n) {
            return Err(StateError::ArraySizes);
        }
        let contacts = self.contact_nodes(&state.contacts)?;
        let mut k = 0;
        for g in self.grains.iter_mut() {
            let p = &mut g.points;
            for i in 0..p.len() {
                p.x[i] = Vec2::from_row_slice(&state.x[2 * k..2 * k + 2]);
                p.v[i] = Vec2::from_row_slice(&state.v[2 * k..2 * k + 2]);
                p.b[i] = Mat2::from_row_slice(&state.b[4 * k..4 * k + 4]);
                p.f[i] = Tensor2::from_row_slice(&state.f[9 * k..9 * k + 9]);
                k += 1;
            }
        }
        self.contacts = contacts;
        for p in self.contacts.iter_mut().filter_map(|c| c.point.as_mut()) {
            p.x = self.grains[p.grain].points.x[p.point];
        }
        self.time = state.time;
        self.step = state.step;
        Ok(())
    }

    /// The contact nodes of `records`, each naming grains, walls and points of this model.
    fn contact_nodes(&self, records: &[ContactRecord]) -> Result<Vec<ContactNode>, StateError> {
        let (grains, walls) = (self.grains.len(), self.walls.len());
        let known = |c: &ContactNode| {
            c.alpha < grains
                && match c.beta {
                    Body::Grain(b) => b < grains,
                    Body::Wall(w) => w < walls,
                }
                && c.point.is_none_or(|p| p.point < self.grains[p.grain].points.len())
        };
        let nodes: Vec<ContactNode> =
            records.iter().enumerate().map(|(row, r)| r.node(row)).collect::<Result<_, _>>()?;
        match nodes.iter().position(|c| !known(c)) {
            Some(row) => Err(StateError::UnknownBody { row }),
            None => Ok(nodes),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{sample_contact as contact, Wall};
    use crate::grain::Grain;
    use crate::grid::Grid;
    use crate::material::{Lame, Material, NeoHookean};

    const H: f64 = 1e-3;

    /// Two touching disks over a floor, as a scenario builds them.
    fn model() -> Model {
        let material = Material::NeoHookean(NeoHookean(Lame { lambda: 1e6, mu: 1e5 }));
        let disk = |x: f64| Grain::disk(Vec2::new(x, 5e-3), 1e-2, H, 2, 1e3, Vec2::zeros(), material);
        let floor = Wall {
            name: "bottom".into(),
            point: Vec2::zeros(),
            normal: Vec2::new(0.0, 1.0),
            velocity: Vec2::zeros(),
            friction: 0.2,
        };
        Model::new(Grid::new(Vec2::zeros(), H), vec![disk(5e-3), disk(15e-3)], vec![floor])
    }

    /// A model moved on from `model()`: points displaced, spun and sheared,
    /// three contacts (one held at a point), time and step advanced.
    fn stepped() -> Model {
        let mut m = model();
        for (g, grain) in m.grains.iter_mut().enumerate() {
            let p = &mut grain.points;
            for i in 0..p.len() {
                let s = (g * 1000 + i) as f64;
                p.x[i] += Vec2::new(1e-7 * s, -3e-8 * s);
                p.v[i] = Vec2::new(0.1 + 1e-3 * s, -0.2);
                p.b[i] = Mat2::new(1.0, 2.0 + s, 3.0, 4.0) * 1e-6;
                p.f[i] = Tensor2::new(1.01, 2e-3 * s, 0.0, -1e-3, 0.99, 0.0, 0.0, 0.0, 1.0);
            }
        }
        let at_point = |grain: usize, beta: Body, beta_node: Option<usize>| {
            let x = m.grains[grain].points.x[7];
            let point =
                PointContact { grain, point: 7, gap: 0.0, recovery: 0.0, x, alpha: Weights::NONE, beta: Weights::NONE };
            ContactNode { point: Some(point), ..contact(beta, beta_node) }
        };
        let (on_wall, of_beta) = (at_point(0, Body::Wall(0), None), at_point(1, Body::Grain(1), Some(9)));
        m.contacts = vec![contact(Body::Grain(1), Some(9)), of_beta, contact(Body::Wall(0), None), on_wall];
        (m.time, m.step) = (1.25e-4, 125);
        m
    }

    fn refusal(edit: impl FnOnce(&mut State)) -> StateError {
        let mut state = stepped().state();
        edit(&mut state);
        let mut m = model();
        let before = m.state();
        let error = m.restore(&state).expect_err("a refused state");
        assert_eq!(m.state(), before, "a refused state leaves the model unchanged");
        error
    }

    /// Each column named in `CONTACT_FIELDS` holds the field of that name,
    /// and the record gives the contact node back.
    #[test]
    fn a_contact_node_round_trips_through_its_record() {
        let column = |name: &str| CONTACT_FIELDS.iter().position(|f| *f == name).unwrap();
        let at_point = |grain: usize, beta: Body, beta_node: Option<usize>| {
            let point = PointContact {
                grain,
                point: 7,
                gap: 0.0,
                recovery: 0.0,
                x: Vec2::zeros(),
                alpha: Weights::NONE,
                beta: Weights::NONE,
            };
            ContactNode { point: Some(point), ..contact(beta, beta_node) }
        };
        for c in [
            contact(Body::Grain(5), Some(9)),
            contact(Body::Wall(1), None),
            at_point(0, Body::Wall(1), None),
            at_point(0, Body::Grain(5), Some(9)),
            at_point(5, Body::Grain(5), Some(9)),
        ] {
            let r = ContactRecord::from(&c).0;
            let (kind, beta, beta_node) = match c.beta {
                Body::Grain(b) => (GRAIN, b as f64, c.beta_node.unwrap() as f64),
                Body::Wall(w) => (WALL, w as f64, -1.0),
            };
            let expected = [
                ("alpha", 0.0),
                ("alpha_node", 17.0),
                ("beta_kind", kind),
                ("beta", beta),
                ("beta_node", beta_node),
                ("node_i", -3.0),
                ("node_j", 40.0),
                ("normal_x", 0.6),
                ("normal_y", -0.8),
                ("tangent_x", 0.8),
                ("tangent_y", 0.6),
                ("reduced_mass", 1.5e-3),
                ("friction", 0.3),
                ("f_n", 12.25),
                ("f_t", -0.125),
                ("point", c.point.map_or(-1.0, |p| p.point as f64)),
                ("point_grain", c.point.map_or(-1.0, |p| p.grain as f64)),
            ];
            assert_eq!(expected.len(), CONTACT_FIELDS.len());
            for (name, value) in expected {
                assert_eq!(r[column(name)], value, "{name}");
            }
            assert_eq!(ContactRecord(r).node(0), Ok(c));
        }
    }

    /// A state restored onto a model built alike is the state taken, bit for
    /// bit, and so are the points and contacts of the model.
    #[test]
    fn a_state_round_trips_through_restore() {
        let original = stepped();
        let state = original.state();
        assert_eq!(state.points_per_grain, original.grains.iter().map(|g| g.points.len()).collect::<Vec<_>>());
        let mut m = model();
        m.restore(&state).unwrap();
        assert_eq!(m.state(), state);
        for (a, b) in m.grains.iter().zip(&original.grains) {
            assert_eq!(
                (&a.points.x, &a.points.v, &a.points.b, &a.points.f),
                (&b.points.x, &b.points.v, &b.points.b, &b.points.f)
            );
        }
        assert_eq!(m.contacts, original.contacts);
        assert_eq!((m.time, m.step), (original.time, original.step));
    }

    /// B and F are stored row by row.
    #[test]
    fn matrices_are_row_major() {
        let state = stepped().state();
        assert_eq!(state.b[..4], [1e-6, 2e-6, 3e-6, 4e-6]);
        assert_eq!(state.f[..9], [1.01, 0.0, 0.0, -1e-3, 0.99, 0.0, 0.0, 0.0, 1.0]);
    }

    /// A rank's state holds the contacts of the pairs whose α it owns, not
    /// those it was sent as β's owner.
    #[test]
    fn a_rank_saves_the_contacts_of_its_grains_alpha() {
        let mut m = stepped();
        m.set_partition(vec![0, 1], 0).unwrap();
        m.contacts.push(ContactNode { alpha: 1, beta: Body::Grain(0), ..contact(Body::Grain(0), Some(4)) });
        let state = m.state();
        assert_eq!(state.points_per_grain[1], 0);
        let own: Vec<ContactRecord> = m.contacts[..4].iter().map(ContactRecord::from).collect();
        assert_eq!(state.contacts, own);
    }

    #[test]
    fn other_grains_or_points_are_refused() {
        let e = refusal(|s| s.points_per_grain.push(3));
        let n: usize = model().grains.iter().map(|g| g.points.len()).sum();
        assert_eq!(
            e.to_string(),
            format!("the checkpoint holds 3 grains ({} points) but the scenario builds 2 grains ({n} points)", n + 3)
        );
        assert!(matches!(refusal(|s| s.points_per_grain[0] -= 1), StateError::PointCounts { .. }));
    }

    #[test]
    fn arrays_of_the_wrong_length_are_refused() {
        let cut = |a: &mut Vec<f64>| {
            a.pop();
        };
        for e in [
            refusal(|s| cut(&mut s.x)),
            refusal(|s| cut(&mut s.v)),
            refusal(|s| cut(&mut s.b)),
            refusal(|s| s.f.push(0.0)),
        ] {
            assert_eq!(e, StateError::ArraySizes);
        }
        assert_eq!(ContactRecord::rows(&[0.0; 18]), Err(StateError::ArraySizes));
        assert_eq!(ContactRecord::rows(&[0.0; 34]).unwrap().len(), 2);
        assert_eq!(
            StateError::ArraySizes.to_string(),
            "the checkpoint's arrays do not match its point and contact counts"
        );
    }

    /// A record that no contact node writes names its row, field and value.
    #[test]
    fn corrupt_contact_records_are_refused() {
        let cases: [(usize, usize, f64); 16] = [
            (0, 0, -1.0),     // α negative
            (0, 1, 2.5),      // α's node not whole
            (0, 2, 2.0),      // β neither grain nor wall
            (1, 3, f64::NAN), // β's index not a number
            (0, 4, -1.0),     // a grain β without its node
            (2, 4, 3.0),      // a wall β with a node
            (0, 5, 0.5),      // the grid node not whole
            (1, 6, f64::INFINITY),
            (0, 8, f64::NAN),  // the normal
            (1, 13, f64::NAN), // f_n
            (3, 15, -2.0),     // the point negative
            (3, 15, 1.5),      // the point not whole
            (0, 16, 0.0),      // a node contact with a point's grain
            (1, 16, -1.0),     // a point without its grain
            (1, 16, 2.0),      // a point of neither grain of the pair
            (3, 16, 1.0),      // a wall's point of another grain than α
        ];
        for (row, field, value) in cases {
            match refusal(|s| s.contacts[row].0[field] = value) {
                StateError::CorruptContact { row: r, field: f, value: v } => {
                    assert_eq!((r, f, v.to_bits()), (row, CONTACT_FIELDS[field], value.to_bits()))
                }
                other => panic!("{other}"),
            }
        }
        assert_eq!(
            refusal(|s| s.contacts[0].0[2] = 7.0).to_string(),
            "corrupt contact record: row 0 has beta_kind = 7"
        );
    }

    #[test]
    fn contacts_with_unknown_grains_walls_or_points_are_refused() {
        for (row, field, value) in [(0, 0, 2.0), (0, 3, 2.0), (2, 3, 1.0), (3, 15, 1e6), (1, 15, 1e6)] {
            assert_eq!(refusal(|s| s.contacts[row].0[field] = value), StateError::UnknownBody { row });
        }
        assert!(StateError::UnknownBody { row: 1 }
            .to_string()
            .starts_with("the checkpoint's contacts name grains, walls or points the scenario does not have"));
    }
}
