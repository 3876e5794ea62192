//! A lazily filled cache of exact pair entries per (shape A, shape B, offset).
//!
//! An entry is computed from the two shapes' columns the first time a pair of those
//! shapes is seen at that offset, and kept. Small shape pairs use a dense table over
//! the offsets at which they can interact; larger pairs (polydisperse beds with grains
//! up to 74 voxels) a hash map (`OffsetMap`) holding only the offsets that actually occurred, so the
//! memory grows with what the bed does, not with the square of the largest grain.

use super::shape::{compute_pair, PairEntry, Shape};
use super::sys::{advise_huge_pages, huge_vec};
use rustc_hash::FxHashMap;

/// Most distinct shapes of a bed or a cell (the tables per shape pair are `n^2`).
pub(crate) const MAX_SHAPES: usize = 1024;

/// Dense tables are used for pairs whose offset box has at most this many cells.
const DENSE_MAX: usize = 1 << 21;
/// Total dense cells allowed over all pairs (4 bytes each: 64 MB at most).
const DENSE_BUDGET: usize = 1 << 24;

#[derive(Debug)]
enum Store {
    /// Per offset: 0 = not computed, 1 = no interaction, k >= 2 = `entries[k - 2]` of
    /// the cache (distinct entries are shared, so the table is 4 bytes per offset).
    /// A 2-byte index would be smaller, but a wide PSD has far more than 65 533
    /// distinct entries (a Fig. 9 bed 744 512 after 1 500 iterations), and those
    /// beyond were kept in a hash map whose look-ups cost 10 % of such runs.
    Dense(Vec<u32>),
    Sparse(OffsetMap),
}

/// The entries of a large pair by offset index: open addressing with linear probing,
/// key and entry side by side in one slot (20 bytes), so that a look-up costs one
/// cache miss, where a general hash map (control bytes apart from the slots) cost two:
/// these look-ups were 31 % of a full-size Fig. 9 bed in its settling.
#[derive(Debug)]
struct OffsetMap {
    /// `(offset index, entry)`, `EMPTY` as the index of a free slot.
    slots: Vec<(u32, PairEntry)>,
    len: usize,
    /// log2 of the slot count.
    bits: u32,
}

impl OffsetMap {
    const EMPTY: u32 = u32::MAX;

    fn new() -> Self {
        let bits = 8;
        OffsetMap {
            slots: vec![(Self::EMPTY, PairEntry::default()); 1 << bits],
            len: 0,
            bits,
        }
    }

    /// Fibonacci hashing: the top `bits` bits of the key times 2^64 / phi.
    #[inline(always)]
    fn home(&self, key: u32) -> usize {
        ((key as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - self.bits)) as usize
    }

    #[inline(always)]
    fn get(&self, key: u32) -> Option<PairEntry> {
        let mask = self.slots.len() - 1;
        let mut h = self.home(key);
        loop {
            let (k, e) = self.slots[h];
            if k == key {
                return Some(e);
            }
            if k == Self::EMPTY {
                return None;
            }
            h = (h + 1) & mask;
        }
    }

    /// Insert an entry for a key that is not in the map.
    fn insert(&mut self, key: u32, e: PairEntry) {
        debug_assert!(key != Self::EMPTY && self.get(key).is_none());
        if 4 * (self.len + 1) > 3 * self.slots.len() {
            // (The large maps in huge pages: their look-ups miss the cache and the TLB.)
            let old = std::mem::replace(
                &mut self.slots,
                huge_vec(2 << self.bits, (Self::EMPTY, PairEntry::default())),
            );
            self.bits += 1;
            self.len = 0;
            for (k, v) in old {
                if k != Self::EMPTY {
                    self.insert(k, v);
                }
            }
        }
        let mask = self.slots.len() - 1;
        let mut h = self.home(key);
        while self.slots[h].0 != Self::EMPTY {
            h = (h + 1) & mask;
        }
        self.slots[h] = (key, e);
        self.len += 1;
    }
}

#[derive(Debug)]
struct Table {
    lo: [i32; 3],
    dims: [i32; 3],
    store: Store,
}

/// Pair entries of every shape pair.
#[derive(Debug)]
pub(crate) struct PairCache {
    /// The shapes, indexed by class.
    pub shapes: Vec<Shape>,
    tables: Vec<Option<Table>>,
    entries: Vec<PairEntry>,
    index: FxHashMap<PairEntry, u32>,
    dense_used: usize,
    /// Entries computed so far (for the design note's figures).
    pub computed: u64,
}

/// The offsets of shape `b` from shape `a` (inclusive bounds) at which the two can
/// interact: bounding boxes at most 2 voxels apart on every axis.
fn offset_box(sa: &Shape, sb: &Shape) -> ([i32; 3], [i32; 3]) {
    (
        [0, 1, 2].map(|k| sa.lo[k] - sb.hi[k] - 2),
        [0, 1, 2].map(|k| sa.hi[k] - sb.lo[k] + 2),
    )
}

impl std::hash::Hash for PairEntry {
    fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
        self.mask.hash(h);
        self.area.hash(h);
    }
}

impl PairCache {
    pub fn new(shapes: Vec<Shape>) -> Self {
        let n = shapes.len();
        PairCache {
            shapes,
            tables: (0..n * n).map(|_| None).collect(),
            entries: Vec::new(),
            index: FxHashMap::default(),
            dense_used: 0,
            computed: 0,
        }
    }

    /// The entry of shape `b` at offset `d` from shape `a`, or `None` when the
    /// bounding boxes are more than 2 voxels apart on some axis (then nothing
    /// interacts).
    #[inline(always)]
    pub fn get(&mut self, a: usize, b: usize, d: [i32; 3]) -> Option<PairEntry> {
        let slot = a * self.shapes.len() + b;
        if let Some(t) = &self.tables[slot] {
            let mut idx: usize = 0;
            for k in 0..3 {
                let u = d[k] - t.lo[k];
                if u < 0 || u >= t.dims[k] {
                    return None;
                }
                idx = idx * t.dims[k] as usize + u as usize;
            }
            if let Store::Dense(v) = &t.store {
                match v[idx] {
                    0 => {}
                    1 => return Some(PairEntry::default()),
                    k => return Some(self.entries[k as usize - 2]),
                }
            }
        }
        self.get_slow(a, b, d)
    }

    /// [`PairCache::get`] without filling: `None` when the entry is not computed yet.
    #[inline(always)]
    pub fn peek(&self, a: usize, b: usize, d: [i32; 3]) -> Option<Option<PairEntry>> {
        let slot = a * self.shapes.len() + b;
        let t = self.tables[slot].as_ref()?;
        let mut idx: usize = 0;
        for k in 0..3 {
            let u = d[k] - t.lo[k];
            if u < 0 || u >= t.dims[k] {
                return Some(None);
            }
            idx = idx * t.dims[k] as usize + u as usize;
        }
        match &t.store {
            Store::Dense(v) => match v[idx] {
                0 => None,
                1 => Some(Some(PairEntry::default())),
                k => Some(Some(self.entries[k as usize - 2])),
            },
            Store::Sparse(m) => m.get(idx as u32).map(Some),
        }
    }

    /// What [`PairCache::get`] returns, without filling the cache: the stored entry, or
    /// one computed here (then the flag is true, and the caller stores it later with
    /// `get`). For threads that share the cache read-only.
    #[inline(always)]
    pub fn lookup(&self, a: usize, b: usize, d: [i32; 3]) -> (Option<PairEntry>, bool) {
        if let Some(e) = self.peek(a, b, d) {
            return (e, false);
        }
        let (sa, sb) = (&self.shapes[a], &self.shapes[b]);
        let (lo, hi) = offset_box(sa, sb);
        if (0..3).any(|k| d[k] < lo[k] || d[k] > hi[k]) {
            return (None, false);
        }
        (Some(compute_pair(sa, sb, d)), true)
    }

    #[cold]
    #[inline(never)]
    fn get_slow(&mut self, a: usize, b: usize, d: [i32; 3]) -> Option<PairEntry> {
        let n = self.shapes.len();
        let slot = a * n + b;
        if self.tables[slot].is_none() {
            self.tables[slot] = Some(self.new_table(a, b));
        }
        let t = self.tables[slot].as_mut().expect("table");
        let mut idx: usize = 0;
        for k in 0..3 {
            let u = d[k] - t.lo[k];
            if u < 0 || u >= t.dims[k] {
                return None;
            }
            idx = idx * t.dims[k] as usize + u as usize;
        }
        match &mut t.store {
            Store::Dense(v) => {
                let e = compute_pair(&self.shapes[a], &self.shapes[b], d);
                self.computed += 1;
                if e == PairEntry::default() {
                    v[idx] = 1;
                } else if let Some(&k) = self.index.get(&e) {
                    v[idx] = k;
                } else {
                    let k = u32::try_from(self.entries.len() + 2).expect("fewer than 2^32 entries");
                    self.entries.push(e);
                    self.index.insert(e, k);
                    v[idx] = k;
                }
                Some(e)
            }
            Store::Sparse(m) => {
                if let Some(e) = m.get(idx as u32) {
                    return Some(e);
                }
                let e = compute_pair(&self.shapes[a], &self.shapes[b], d);
                m.insert(idx as u32, e);
                self.computed += 1;
                Some(e)
            }
        }
    }

    fn new_table(&mut self, a: usize, b: usize) -> Table {
        let (lo, hi) = offset_box(&self.shapes[a], &self.shapes[b]);
        let dims = [0, 1, 2].map(|k| hi[k] - lo[k] + 1);
        let cells = dims.iter().map(|&v| v as usize).product::<usize>();
        let store = if cells <= DENSE_MAX && self.dense_used + cells <= DENSE_BUDGET {
            self.dense_used += cells;
            // Zeroed pages not touched yet: advised before the first entry goes in.
            let v = vec![0u32; cells];
            advise_huge_pages(&v);
            Store::Dense(v)
        } else {
            Store::Sparse(OffsetMap::new())
        };
        Table { lo, dims, store }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The offset map finds what a reference map holds, through its growths, for keys
    /// that collide in the low and the high bits.
    #[test]
    fn offset_map_agrees_with_a_hash_map() {
        let mut m = OffsetMap::new();
        let mut reference = std::collections::HashMap::new();
        let mut x = 12345u32;
        for k in 0..20_000u32 {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let key = match k % 3 {
                0 => x >> 4,
                1 => k << 12,
                _ => k,
            };
            if reference.contains_key(&key) {
                continue;
            }
            let e = PairEntry {
                mask: key,
                area: [k as u16; 6],
            };
            m.insert(key, e);
            reference.insert(key, e);
        }
        assert_eq!(m.len, reference.len());
        assert!(4 * m.len <= 3 * m.slots.len());
        for (&key, &e) in &reference {
            assert_eq!(m.get(key), Some(e));
        }
        for key in [1u32 << 31, 7, 99_999_999] {
            assert_eq!(m.get(key), reference.get(&key).copied());
        }
    }
}
