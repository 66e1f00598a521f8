//! The byte layout of every type that crosses ranks, written once per type
//! (`Wire`) on top of the little-endian numbers of `codec`. A message is a
//! plain concatenation of items, with no header: its reader knows from the
//! exchange (`phases`) which type it holds and reads items until the end.
//!
//! Numbers are 8 bytes each: `f64`, `u64`, `usize` (as u64) and `i64`; a
//! `Vec2` is x then y; a tuple is its fields in order; a `Vec` is its length
//! (usize) then its items.

use super::codec::{Reader, Writer};
use super::phases::ActivePair;
use crate::contact::delassus::BlockRows;
use crate::contact::{Body, ContactNode, ContactSide, PointContact, SideNode, SidePoint, Weights};
use crate::grain::SurfaceArc;
use crate::grid::{Mat2, Vec2, Window, MAX_STENCIL};

/// A type's byte layout in messages: `read` takes back exactly what `write`
/// appended.
pub trait Wire: Sized {
    fn write(&self, w: &mut Writer);
    fn read(r: &mut Reader) -> Self;
}

/// Every item of a message, in the order written.
pub fn decode<T: Wire>(bytes: &[u8]) -> Vec<T> {
    let mut r = Reader::new(bytes);
    let mut items = Vec::new();
    while !r.is_empty() {
        items.push(T::read(&mut r));
    }
    items
}

impl Wire for f64 {
    fn write(&self, w: &mut Writer) {
        w.f64(*self);
    }
    fn read(r: &mut Reader) -> f64 {
        r.f64()
    }
}

impl Wire for usize {
    fn write(&self, w: &mut Writer) {
        w.usize(*self);
    }
    fn read(r: &mut Reader) -> usize {
        r.usize()
    }
}

impl Wire for i64 {
    fn write(&self, w: &mut Writer) {
        w.i64(*self);
    }
    fn read(r: &mut Reader) -> i64 {
        r.i64()
    }
}

impl Wire for Vec2 {
    fn write(&self, w: &mut Writer) {
        w.vec2(*self);
    }
    fn read(r: &mut Reader) -> Vec2 {
        r.vec2()
    }
}

impl<A: Wire, B: Wire> Wire for (A, B) {
    fn write(&self, w: &mut Writer) {
        self.0.write(w);
        self.1.write(w);
    }
    fn read(r: &mut Reader) -> (A, B) {
        let a = A::read(r);
        (a, B::read(r))
    }
}

impl<A: Wire, B: Wire, C: Wire> Wire for (A, B, C) {
    fn write(&self, w: &mut Writer) {
        self.0.write(w);
        self.1.write(w);
        self.2.write(w);
    }
    fn read(r: &mut Reader) -> (A, B, C) {
        let a = A::read(r);
        let b = B::read(r);
        (a, b, C::read(r))
    }
}

/// Its length, then its items.
impl<T: Wire> Wire for Vec<T> {
    fn write(&self, w: &mut Writer) {
        w.usize(self.len());
        self.iter().for_each(|x| x.write(w));
    }
    fn read(r: &mut Reader) -> Vec<T> {
        (0..r.usize()).map(|_| T::read(r)).collect()
    }
}

/// lower x, lower y (i64), then shape x, shape y (usize).
impl Wire for Window {
    fn write(&self, w: &mut Writer) {
        w.i64(self.lower[0]);
        w.i64(self.lower[1]);
        w.usize(self.shape[0]);
        w.usize(self.shape[1]);
    }
    fn read(r: &mut Reader) -> Window {
        Window { lower: [r.i64(), r.i64()], shape: [r.usize(), r.usize()] }
    }
}

/// One i64: a grain's index, or −1 − a wall's.
impl Wire for Body {
    fn write(&self, w: &mut Writer) {
        w.i64(match *self {
            Body::Grain(b) => b as i64,
            Body::Wall(k) => -1 - k as i64,
        });
    }
    fn read(r: &mut Reader) -> Body {
        match r.i64() {
            code if code >= 0 => Body::Grain(code as usize),
            code => Body::Wall((-1 - code) as usize),
        }
    }
}

/// One i64: the candidate pair's index, or −1 − the grain of a wall pair.
impl Wire for ActivePair {
    fn write(&self, w: &mut Writer) {
        w.i64(match *self {
            ActivePair::Candidate(k) => k as i64,
            ActivePair::Wall(g) => -1 - g as i64,
        });
    }
    fn read(r: &mut Reader) -> ActivePair {
        match r.i64() {
            k if k >= 0 => ActivePair::Candidate(k as usize),
            g => ActivePair::Wall((-1 - g) as usize),
        }
    }
}

/// α, α's node (usize), β (`Body`), β's node (i64, −1 for none), the
/// common-grid node (2 × i64), normal, tangent, m*, μ_f, f_n, f_t, and a
/// point contact's point (i64, −1 for none) and gap; a point contact then
/// its point's grain (usize), position, and α's and β's `Weights`.
impl Wire for ContactNode {
    fn write(&self, w: &mut Writer) {
        w.usize(self.alpha);
        w.usize(self.alpha_node);
        self.beta.write(w);
        w.i64(self.beta_node.map_or(-1, |b| b as i64));
        w.i64(self.node[0]);
        w.i64(self.node[1]);
        w.vec2(self.normal);
        w.vec2(self.tangent);
        [self.reduced_mass, self.friction, self.f_n, self.f_t].into_iter().for_each(|x| w.f64(x));
        w.i64(self.point.map_or(-1, |p| p.point as i64));
        w.f64(self.point.map_or(0.0, |p| p.gap));
        if let Some(p) = &self.point {
            w.usize(p.grain);
            w.vec2(p.x);
            w.f64(p.recovery);
            p.alpha.write(w);
            p.beta.write(w);
        }
    }
    fn read(r: &mut Reader) -> ContactNode {
        ContactNode {
            alpha: r.usize(),
            alpha_node: r.usize(),
            beta: Body::read(r),
            beta_node: usize::try_from(r.i64()).ok(),
            node: [r.i64(), r.i64()],
            normal: r.vec2(),
            tangent: r.vec2(),
            reduced_mass: r.f64(),
            friction: r.f64(),
            f_n: r.f64(),
            f_t: r.f64(),
            point: {
                let (point, gap) = (r.i64(), r.f64());
                usize::try_from(point).ok().map(|point| {
                    let (grain, x, recovery) = (r.usize(), r.vec2(), r.f64());
                    let alpha = Weights::read(r);
                    PointContact { grain, point, gap, recovery, x, alpha, beta: Weights::read(r) }
                })
            },
        }
    }
}

/// The number of nodes, then each node (u64) and its weight.
impl Wire for Weights {
    fn write(&self, w: &mut Writer) {
        w.usize(self.len());
        self.iter().for_each(|(a, n)| {
            w.u64(a as u64);
            w.f64(n);
        });
    }
    fn read(r: &mut Reader) -> Weights {
        let len = r.usize();
        Weights::new((0..len).map(|_| (r.u64() as usize, r.f64())).collect::<Vec<_>>())
    }
}

/// The active node's index, the node (2 × i64), its mass and mass gradient.
impl Wire for SideNode {
    fn write(&self, w: &mut Writer) {
        w.usize(self.active);
        w.i64(self.node[0]);
        w.i64(self.node[1]);
        w.f64(self.mass);
        w.vec2(self.mass_gradient);
    }
    fn read(r: &mut Reader) -> SideNode {
        SideNode { active: r.usize(), node: [r.i64(), r.i64()], mass: r.f64(), mass_gradient: r.vec2() }
    }
}

/// The end position, the half-size, the stencil's length, its first `len`
/// side-node indices (u64 each; `u32::MAX` for none), then the point's index
/// (usize), position, V⁰, F row by row (4 × f64), the stencil's lowest node
/// (2 × i64), its `len` weights, its `len` active nodes (u64 each), its `len`
/// weight gradients (2 × f64), its `len` nodal masses, and whether it has a
/// boundary arc (u64, 0 or 1), then the arc's centre, radius, mid angle and
/// half angle (5 × f64) and the next arc's point (usize).
impl Wire for SidePoint {
    fn write(&self, w: &mut Writer) {
        w.vec2(self.end);
        w.f64(self.half_size);
        w.usize(self.len);
        self.nodes[..self.len].iter().for_each(|&k| w.u64(k as u64));
        w.usize(self.point);
        w.vec2(self.x);
        w.f64(self.vol0);
        [self.f[(0, 0)], self.f[(0, 1)], self.f[(1, 0)], self.f[(1, 1)]].into_iter().for_each(|x| w.f64(x));
        w.i64(self.lowest[0]);
        w.i64(self.lowest[1]);
        self.weights[..self.len].iter().for_each(|&n| w.f64(n));
        self.active[..self.len].iter().for_each(|&a| w.u64(a as u64));
        self.grad[..self.len].iter().for_each(|&g| w.vec2(g));
        self.mass[..self.len].iter().for_each(|&m| w.f64(m));
        w.u64(self.arc.is_some() as u64);
        if let Some(arc) = &self.arc {
            w.vec2(arc.center);
            [arc.radius, arc.mid, arc.half_angle].into_iter().for_each(|x| w.f64(x));
            w.usize(arc.next);
        }
    }
    fn read(r: &mut Reader) -> SidePoint {
        let (end, half_size, len) = (r.vec2(), r.f64(), r.usize());
        let nodes: [u32; MAX_STENCIL] = std::array::from_fn(|k| if k < len { r.u64() as u32 } else { u32::MAX });
        let (point, x, vol0) = (r.usize(), r.vec2(), r.f64());
        let f = Mat2::new(r.f64(), r.f64(), r.f64(), r.f64());
        let lowest = [r.i64(), r.i64()];
        let weights: [f64; MAX_STENCIL] = std::array::from_fn(|k| if k < len { r.f64() } else { 0.0 });
        let active: [u32; MAX_STENCIL] = std::array::from_fn(|k| if k < len { r.u64() as u32 } else { u32::MAX });
        let grad: [Vec2; MAX_STENCIL] = std::array::from_fn(|k| if k < len { r.vec2() } else { Vec2::zeros() });
        let mass: [f64; MAX_STENCIL] = std::array::from_fn(|k| if k < len { r.f64() } else { 0.0 });
        let arc = (r.u64() == 1).then(|| SurfaceArc {
            center: r.vec2(),
            radius: r.f64(),
            mid: r.f64(),
            half_angle: r.f64(),
            next: r.usize(),
        });
        SidePoint { point, x, end, half_size, vol0, f, arc, lowest, weights, active, grad, mass, nodes, len }
    }
}

/// The grain, its centre, its wave speed, its nodes (`Vec<SideNode>`), its
/// points (`Vec<SidePoint>`).
impl Wire for ContactSide {
    fn write(&self, w: &mut Writer) {
        w.usize(self.grain);
        w.vec2(self.center);
        w.f64(self.wave_speed);
        self.nodes.write(w);
        self.points.write(w);
    }
    fn read(r: &mut Reader) -> ContactSide {
        let grain = r.usize();
        let center = r.vec2();
        let wave_speed = r.f64();
        let nodes = Vec::read(r);
        ContactSide { grain, center, wave_speed, nodes, points: Vec::read(r) }
    }
}

/// The width, the first own column, the columns of the pairs acting on the
/// grain as `Vec<(PairKey, usize)>` sorted by pair, the rows (`Vec<f64>`).
impl Wire for BlockRows {
    fn write(&self, w: &mut Writer) {
        w.usize(self.width);
        w.usize(self.own);
        let mut columns: Vec<(&(usize, Body), &usize)> = self.columns.iter().collect();
        columns.sort_unstable();
        w.usize(columns.len());
        for (k, first) in columns {
            (*k, *first).write(w);
        }
        self.rows.write(w);
    }
    fn read(r: &mut Reader) -> BlockRows {
        let (width, own) = (r.usize(), r.usize());
        let columns = (0..r.usize()).map(|_| <((usize, Body), usize)>::read(r)).collect();
        BlockRows { columns, width, own, rows: Vec::read(r) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::sample_contact as contact;

    fn bytes(x: &impl Wire) -> Vec<u8> {
        let mut w = Writer::default();
        x.write(&mut w);
        w.into_bytes()
    }

    fn round_trip<T: Wire>(x: &T) -> T {
        let b = bytes(x);
        let mut r = Reader::new(&b);
        let back = T::read(&mut r);
        assert!(r.is_empty(), "read back fewer bytes than written");
        back
    }

    /// A body is one i64 (a grain's index, −1 − a wall's); a contact node
    /// 16 numbers, a missing β node or point −1; a point contact then its
    /// grain, position, recovery time and both grains' weights (a count, then node and
    /// weight each).
    #[test]
    fn bodies_and_contact_nodes() {
        assert_eq!(bytes(&Body::Grain(3)), 3i64.to_le_bytes());
        assert_eq!(bytes(&Body::Wall(0)), (-1i64).to_le_bytes());
        assert_eq!(bytes(&ActivePair::Wall(4)), (-5i64).to_le_bytes());
        let point = |grain: usize, beta: Weights| PointContact {
            grain,
            point: 33,
            gap: -2.5e-6,
            recovery: 3e-6,
            x: Vec2::new(1e-3, -2e-3),
            alpha: Weights::new([(4, 0.25), (5, 0.75)]),
            beta,
        };
        let on_wall = ContactNode { point: Some(point(0, Weights::NONE)), ..contact(Body::Wall(0), None) };
        let beta = Weights::new([(8, 0.5), (2, 0.375), (1, 0.125)]);
        let of_beta = ContactNode { point: Some(point(5, beta)), ..contact(Body::Grain(5), Some(8)) };
        for c in [contact(Body::Grain(5), Some(9)), contact(Body::Wall(1), None)] {
            assert_eq!(bytes(&c).len(), 16 * 8);
            assert_eq!(round_trip(&c), c);
        }
        assert_eq!(bytes(&on_wall).len(), (16 + 4 + 1 + 2 * 2 + 1) * 8);
        assert_eq!(bytes(&of_beta).len(), (16 + 4 + 1 + 2 * 2 + 1 + 3 * 2) * 8);
        for c in [on_wall, of_beta] {
            assert_eq!(round_trip(&c), c);
        }
        assert_eq!(bytes(&contact(Body::Wall(1), None))[24..32], (-1i64).to_le_bytes());
    }

    /// A side's points carry only their stencil's entries; the others read
    /// back as none.
    #[test]
    fn contact_sides() {
        let mut nodes = [u32::MAX; MAX_STENCIL];
        nodes[..3].copy_from_slice(&[0, u32::MAX, 1]);
        let side = ContactSide {
            grain: 7,
            center: Vec2::new(1e-2, 2e-2),
            wave_speed: 78.0,
            nodes: (0..2)
                .map(|k| SideNode {
                    active: 10 + k,
                    node: [k as i64, -1],
                    mass: 0.5,
                    mass_gradient: Vec2::new(1.0, -2.0),
                })
                .collect(),
            points: vec![SidePoint {
                point: 12,
                x: Vec2::new(2.5, 3.5),
                end: Vec2::new(3.0, 4.0),
                half_size: 0.25,
                vol0: 0.2,
                f: Mat2::new(1.1, 0.2, -0.1, 0.9),
                arc: Some(SurfaceArc {
                    center: Vec2::new(-0.3, 0.1),
                    radius: 2.0,
                    mid: 2.8,
                    half_angle: 0.05,
                    next: 13,
                }),
                lowest: [3, -4],
                weights: [0.5, 0.25, 0.25, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                active: [7, u32::MAX, 9, u32::MAX, u32::MAX, u32::MAX, u32::MAX, u32::MAX, u32::MAX],
                grad: std::array::from_fn(|k| if k < 3 { Vec2::new(k as f64, -0.5) } else { Vec2::zeros() }),
                mass: [0.1, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                nodes,
                len: 3,
            }],
        };
        let point = 2 + 1 + 1 + 3 + 1 + 2 + 1 + 4 + 2 + 3 + 3 + 2 * 3 + 3 + 1 + 6;
        assert_eq!(bytes(&side).len(), (1 + 2 + 1 + 1 + 2 * 6 + 1 + point) * 8);
        assert_eq!(round_trip(&side), side);
        let without_arc =
            ContactSide { points: vec![SidePoint { arc: None, ..side.points[0].clone() }], ..side.clone() };
        assert_eq!(bytes(&without_arc).len(), bytes(&side).len() - 6 * 8);
        assert_eq!(round_trip(&without_arc), without_arc);
    }

    /// Compliance rows go with their columns sorted by pair, whatever the
    /// map's order, so equal rows make equal messages.
    #[test]
    fn block_rows() {
        let keys = [(4, Body::Wall(0)), (1, Body::Grain(4)), (4, Body::Grain(6))];
        let rows = BlockRows {
            columns: keys.iter().enumerate().map(|(k, &key)| (key, 2 * k)).collect(),
            width: 6,
            own: 2,
            rows: (0..12).map(|k| k as f64 * 0.5).collect(),
        };
        let reversed = BlockRows {
            columns: keys.iter().enumerate().rev().map(|(k, &key)| (key, 2 * k)).collect(),
            ..rows.clone()
        };
        assert_eq!(bytes(&rows), bytes(&reversed));
        let first_key = &bytes(&rows)[3 * 8..5 * 8];
        assert_eq!(first_key, bytes(&(1usize, Body::Grain(4))));
        let back = round_trip(&((4usize, Body::Grain(6)), rows.clone()));
        assert_eq!(back.0, (4, Body::Grain(6)));
        assert_eq!((back.1.columns, back.1.width, back.1.own, back.1.rows), (rows.columns, 6, 2, rows.rows));
    }

    /// A message is its items back to back.
    #[test]
    fn messages() {
        let items =
            vec![(0usize, Window { lower: [-2, 3], shape: [4, 5] }), (3, Window { lower: [0, 0], shape: [0, 0] })];
        let mut w = Writer::default();
        items.iter().for_each(|x| x.write(&mut w));
        let b = w.into_bytes();
        assert_eq!(b.len(), 2 * 5 * 8);
        assert_eq!(decode::<(usize, Window)>(&b), items);
        assert!(decode::<f64>(&[]).is_empty());
    }
}
