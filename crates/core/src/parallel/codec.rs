//! Little-endian encoding of the numbers ranks exchange.

use crate::grid::Vec2;

/// Appends numbers to a message.
#[derive(Default)]
pub struct Writer(Vec<u8>);

impl Writer {
    pub fn f64(&mut self, x: f64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }

    pub fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }

    pub fn usize(&mut self, x: usize) {
        self.u64(x as u64);
    }

    pub fn i64(&mut self, x: i64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }

    pub fn vec2(&mut self, v: Vec2) {
        self.f64(v.x);
        self.f64(v.y);
    }

    pub fn into_bytes(self) -> Vec<u8> {
        self.0
    }
}

/// Reads numbers back in the order they were written; running past the end
/// is a bug in the sender's or receiver's plan, so it panics.
pub struct Reader<'a> {
    bytes: &'a [u8],
}

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> Reader<'a> {
        Reader { bytes }
    }

    fn take(&mut self) -> [u8; 8] {
        let (head, rest) = self.bytes.split_at(8);
        self.bytes = rest;
        head.try_into().expect("8 bytes")
    }

    pub fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }

    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }

    pub fn usize(&mut self) -> usize {
        self.u64() as usize
    }

    pub fn i64(&mut self) -> i64 {
        i64::from_le_bytes(self.take())
    }

    pub fn vec2(&mut self) -> Vec2 {
        Vec2::new(self.f64(), self.f64())
    }

    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }
}
