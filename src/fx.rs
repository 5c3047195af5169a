//! A small, fast, deterministic hash (the FxHash of rustc) and an arena-backed table of
//! fixed-width `u32` keys. Used only for lookup; nothing iterates a hash map into output.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

const SEED: u64 = 0x51_7c_c1_b7_27_22_0a_95;

/// The FxHash function: not DoS-resistant, but fast and the same on every run.
#[derive(Default, Clone, Copy)]
pub struct FxHasher {
    hash: u64,
}

impl FxHasher {
    #[inline]
    fn add(&mut self, w: u64) {
        self.hash = (self.hash.rotate_left(5) ^ w).wrapping_mul(SEED);
    }
}

impl Hasher for FxHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            let mut b = [0u8; 8];
            b.copy_from_slice(c);
            self.add(u64::from_le_bytes(b));
        }
        let rest = chunks.remainder();
        if !rest.is_empty() {
            let mut b = [0u8; 8];
            b[..rest.len()].copy_from_slice(rest);
            self.add(u64::from_le_bytes(b));
        }
    }
    #[inline]
    fn write_u8(&mut self, i: u8) {
        self.add(u64::from(i));
    }
    #[inline]
    fn write_u32(&mut self, i: u32) {
        self.add(u64::from(i));
    }
    #[inline]
    fn write_u64(&mut self, i: u64) {
        self.add(i);
    }
    #[inline]
    fn write_usize(&mut self, i: usize) {
        self.add(i as u64);
    }
    #[inline]
    fn write_i32(&mut self, i: i32) {
        self.add(i as u32 as u64);
    }
    #[inline]
    fn finish(&self) -> u64 {
        self.hash
    }
}

pub type FxBuild = BuildHasherDefault<FxHasher>;
pub type FxHashMap<K, V> = HashMap<K, V, FxBuild>;

pub fn map<K, V>() -> FxHashMap<K, V> {
    HashMap::with_hasher(FxBuild::default())
}

fn hash_slice(s: &[u32]) -> u64 {
    let mut h = FxHasher::default();
    for &w in s {
        h.add(u64::from(w));
    }
    // Final mix so that the low bits used for the slot index depend on every word.
    let x = h.hash;
    (x ^ (x >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9) ^ (x >> 32)
}

/// Interning table for keys of `stride` words: key ↦ dense id `0, 1, 2, …` in insertion order.
/// The keys live in one arena; the hash index stores ids only.
pub struct StateTable {
    stride: usize,
    data: Vec<u32>,
    slots: Vec<u32>,
    len: usize,
}

impl StateTable {
    pub fn new(stride: usize) -> StateTable {
        StateTable {
            stride,
            data: Vec::new(),
            slots: vec![0; 64],
            len: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn get(&self, id: u32) -> &[u32] {
        let s = id as usize * self.stride;
        &self.data[s..s + self.stride]
    }

    /// The id of `key`, if present.
    pub fn find(&self, key: &[u32]) -> Option<u32> {
        let mask = self.slots.len() - 1;
        let mut i = hash_slice(key) as usize & mask;
        loop {
            let v = self.slots[i];
            if v == 0 {
                return None;
            }
            if self.get(v - 1) == key {
                return Some(v - 1);
            }
            i = (i + 1) & mask;
        }
    }

    /// Inserts `key`; returns its id and whether it was new.
    pub fn insert(&mut self, key: &[u32]) -> (u32, bool) {
        debug_assert_eq!(key.len(), self.stride);
        if (self.len + 1) * 2 > self.slots.len() {
            self.grow();
        }
        let mask = self.slots.len() - 1;
        let mut i = hash_slice(key) as usize & mask;
        loop {
            let v = self.slots[i];
            if v == 0 {
                let id = self.len as u32;
                self.data.extend_from_slice(key);
                self.len += 1;
                self.slots[i] = id + 1;
                return (id, true);
            }
            if self.get(v - 1) == key {
                return (v - 1, false);
            }
            i = (i + 1) & mask;
        }
    }

    fn grow(&mut self) {
        let n = self.slots.len() * 2;
        let mut slots = vec![0u32; n];
        let mask = n - 1;
        for id in 0..self.len as u32 {
            let mut i = hash_slice(self.get(id)) as usize & mask;
            while slots[i] != 0 {
                i = (i + 1) & mask;
            }
            slots[i] = id + 1;
        }
        self.slots = slots;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_interns_in_insertion_order() {
        let mut t = StateTable::new(3);
        let mut ids = Vec::new();
        for i in 0..1000u32 {
            let (id, new) = t.insert(&[i, i * 7, i % 13]);
            assert!(new);
            ids.push(id);
        }
        assert_eq!(ids, (0..1000).collect::<Vec<_>>());
        for i in 0..1000u32 {
            assert_eq!(t.insert(&[i, i * 7, i % 13]), (i, false));
            assert_eq!(t.find(&[i, i * 7, i % 13]), Some(i));
            assert_eq!(t.get(i), &[i, i * 7, i % 13]);
        }
        assert_eq!(t.find(&[1, 2, 3]), None);
        assert_eq!(t.len(), 1000);
    }
}
