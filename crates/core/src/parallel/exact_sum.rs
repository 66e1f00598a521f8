//! Exact summation (Shewchuk 1997, "Adaptive precision floating-point
//! arithmetic"; the algorithm of Python's `math.fsum`): the sum is kept as
//! non-overlapping partials, so its correctly rounded value does not depend
//! on the order of the terms, nor on how they were split between ranks.

use super::{Reader, Wire, Writer};

#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExactSum {
    /// Non-overlapping partials, increasing in magnitude.
    partials: Vec<f64>,
    /// The plain sum of non-finite terms (NaN or ±inf propagate as usual).
    special: f64,
}

impl ExactSum {
    pub fn add(&mut self, mut x: f64) {
        if !x.is_finite() {
            self.special += x;
            return;
        }
        let mut kept = 0;
        for j in 0..self.partials.len() {
            let mut y = self.partials[j];
            if x.abs() < y.abs() {
                std::mem::swap(&mut x, &mut y);
            }
            let hi = x + y;
            let lo = y - (hi - x);
            if lo != 0.0 {
                self.partials[kept] = lo;
                kept += 1;
            }
            x = hi;
        }
        self.partials.truncate(kept);
        self.partials.push(x);
    }

    pub fn merge(&mut self, other: &ExactSum) {
        other.partials.iter().for_each(|&p| self.add(p));
        self.special += other.special;
    }

    /// The exact sum rounded to nearest (ties to even).
    pub fn value(&self) -> f64 {
        if self.special != 0.0 || self.special.is_nan() {
            return self.special;
        }
        let p = &self.partials;
        let Some(mut n) = p.len().checked_sub(1) else { return 0.0 };
        let mut hi = p[n];
        let mut lo = 0.0;
        while n > 0 {
            let x = hi;
            n -= 1;
            let y = p[n];
            hi = x + y;
            lo = y - (hi - x);
            if lo != 0.0 {
                break;
            }
        }
        // Round half-way cases the way the exact sum says (fsum's correction).
        if n > 0 && ((lo < 0.0 && p[n - 1] < 0.0) || (lo > 0.0 && p[n - 1] > 0.0)) {
            let y = lo * 2.0;
            let x = hi + y;
            if y == x - hi {
                hi = x;
            }
        }
        hi
    }
}

/// The plain sum of the non-finite terms, then the partials (`Vec<f64>`).
impl Wire for ExactSum {
    fn write(&self, w: &mut Writer) {
        w.f64(self.special);
        self.partials.write(w);
    }

    fn read(r: &mut Reader) -> ExactSum {
        let special = r.f64();
        ExactSum { partials: Vec::read(r), special }
    }
}

impl FromIterator<f64> for ExactSum {
    fn from_iter<I: IntoIterator<Item = f64>>(terms: I) -> ExactSum {
        let mut s = ExactSum::default();
        terms.into_iter().for_each(|x| s.add(x));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference: the exact sum of 1e16, 1, -1e16 is 1 (naive left-to-right gives 0);
    /// and any permutation or split of a badly conditioned list gives the same value.
    #[test]
    fn order_and_split_independent() {
        let s: ExactSum = [1e16, 1.0, -1e16].into_iter().collect();
        assert_eq!(s.value(), 1.0);
        let terms: Vec<f64> = (0..1000).map(|k| ((k * 7919 % 1000) as f64 - 500.0) * 10f64.powi(k % 30 - 15)).collect();
        let forward: ExactSum = terms.iter().copied().collect();
        let backward: ExactSum = terms.iter().rev().copied().collect();
        let (a, b) = terms.split_at(377);
        let mut split: ExactSum = b.iter().copied().collect();
        split.merge(&a.iter().copied().collect());
        assert_eq!(forward.value(), backward.value());
        assert_eq!(forward.value(), split.value());
    }

    #[test]
    fn round_trips_through_bytes() {
        let s: ExactSum = [0.1, 0.2, 0.3].into_iter().collect();
        let mut w = Writer::default();
        s.write(&mut w);
        let bytes = w.into_bytes();
        assert_eq!(ExactSum::read(&mut Reader::new(&bytes)), s);
    }
}
