//! Neighbour lists: per particle, the bodies within a list gap of it at its last
//! rebuild, kept symmetric, rebuilt when the particle has drifted more than `SKIN`
//! from where its list was built (see [`Bed::refresh`]).

use super::{Bed, INTERACT_GAP};
use crate::engine::shape::separation;

/// Neighbour lists: a particle's list is rebuilt when it has moved more than this many
/// voxels (Chebyshev) from where the list was built.
pub(super) const SKIN: i32 = 2;
/// Neighbour lists hold every body within this bounding-box gap at the time of a
/// rebuild: between two rebuilds of either member the gap of a pair shrinks by at most
/// `3 * SKIN` (see `refresh`), so every pair within `INTERACT_GAP` is listed.
pub(super) const LIST_GAP: i32 = INTERACT_GAP + 3 * SKIN;
/// The list gap of beds on several workers ([`Bed::sweep`]), whose lists are rebuilt
/// only at the end of an iteration: a particle can then be `SKIN + 1` from its list's
/// place while the list is used, and the other member of a pair move `2 SKIN + 1`
/// since the last rebuild of either list (see `refresh`).
pub(super) const SWEEP_LIST_GAP: i32 = INTERACT_GAP + 3 * SKIN + 2;

/// One entry of a neighbour list: the other particle, its shape, and the periodic
/// shift to add to the difference of the unwrapped positions; and a hint, `rev`, of
/// where the other particle's list holds the entry back to this one (see
/// `refresh_one`; `NO_REV` when unknown). The hint is checked before it is used and
/// never decides what a list holds.
#[derive(Debug, Clone, Copy)]
pub(super) struct Nb {
    pub(super) j: u32,
    pub(super) shape: u16,
    rev: u16,
    sx: i32,
    sy: i32,
}

/// [`Nb::rev`] of an entry whose back entry's place is not known.
const NO_REV: u16 = u16::MAX;

impl Nb {
    /// The entry's identity (all fields but the hint) as one number: equal keys, the
    /// same body at the same periodic shift.
    #[inline(always)]
    fn key(&self) -> u128 {
        (self.j as u128)
            | (self.shape as u128) << 32
            | (self.sx as u32 as u128) << 64
            | (self.sy as u32 as u128) << 96
    }

    /// The entry that lists particle `i` (of shape `shape`) in `self.j`'s list, with the
    /// hint `rev`: the opposite shift.
    #[inline(always)]
    fn back(&self, i: usize, shape: usize, rev: u16) -> Nb {
        Nb {
            j: i as u32,
            shape: shape as u16,
            rev,
            sx: -self.sx,
            sy: -self.sy,
        }
    }
}

/// The place of the entry of key `key` in `list`: at `hint` if it is there (one read),
/// else by a scan.
#[inline(always)]
fn find_entry(list: &[Nb], key: u128, hint: u16) -> Option<usize> {
    let h = hint as usize;
    if list.get(h).is_some_and(|e| e.key() == key) {
        Some(h)
    } else {
        list.iter().position(|e| e.key() == key)
    }
}

/// A list position as a [`Nb::rev`] hint.
#[inline(always)]
fn rev_of(q: usize) -> u16 {
    u16::try_from(q).unwrap_or(NO_REV)
}

/// How many particles ahead a worker prefetches neighbour lists.
pub(super) const PREFETCH_AHEAD: usize = 2;

/// Offset of a listed body's reference voxel from `up` (the listing particle's
/// unwrapped position), given the body's unwrapped position `q`.
#[inline(always)]
pub(super) fn listed_offset(nb: &Nb, q: [i32; 3], up: [i32; 3]) -> [i32; 3] {
    [q[0] - up[0] + nb.sx, q[1] - up[1] + nb.sy, q[2] - up[2]]
}

impl Bed {
    /// Rebuild the neighbour list of particle `i` from the cell grid: every other body
    /// (and periodic image) within the list gap of it now; enter `i` in the lists of
    /// those bodies and remove it from the lists of the bodies it no longer finds.
    /// Invariant: whenever two bodies, neither of them in provable free fall, are
    /// within `INTERACT_GAP` of each other, each is in the other's list.
    /// Proof, one worker: let `T` be the last rebuild of either list; every particle not
    /// falling stays within `SKIN` of the position of its last rebuild (it is rebuilt
    /// right after the move that takes it further), so since `T` the rebuilt one moved
    /// at most `SKIN` and the other at most `2 SKIN`; the gap of the pair at `T` was at
    /// most `INTERACT_GAP + 3 SKIN = LIST_GAP`, so `T`'s query found it, and the lists
    /// are symmetric (a rebuild enters the particle in the lists of the bodies it finds
    /// and removes it from the lists of those it no longer finds), so `T` put the pair
    /// in both. Several workers ([`Bed::sweep`]): lists
    /// are rebuilt after all moves of an iteration, so a particle is at most `SKIN + 1`
    /// from its list's place while the list is used, and at `T` the other was within
    /// `SKIN` of its own (every list further away is rebuilt in the same pass): the gap
    /// shrinks by at most `(SKIN + 1) + (2 SKIN + 1)`, hence `SWEEP_LIST_GAP`. A falling
    /// particle is not rebuilt while it falls (nothing active comes near it) and is
    /// rebuilt when it stops. Lists may hold bodies that moved away since (they cost a
    /// touch test). A list that grew much since its rebuild is rebuilt.
    pub(super) fn refresh(&mut self, i: usize) {
        self.refresh_one(i);
        while let Some(j) = self.pending.pop() {
            let j = j as usize;
            if self.nbrs[j].len() > self.nbr_cap(j) {
                self.refresh_one(j);
            }
        }
    }

    #[inline]
    fn nbr_cap(&self, j: usize) -> usize {
        2 * self.nbr_base[j] + 32
    }

    fn refresh_one(&mut self, i: usize) {
        self.anchor[i] = self.upos[i];
        let s = self.shape_of[i];
        let p = self.pos[i];
        let mut old = std::mem::take(&mut self.nbrs[i]);
        let mut list = std::mem::take(&mut self.spare_list);
        list.clear();
        {
            let shapes = &self.cache.shapes;
            let upos = &self.upos;
            let a = &shapes[s];
            let ui = upos[i];
            let id = i as u32;
            let gap = self.list_gap;
            self.grid.query(&self.pos, p, a.ext, gap, |r, d| {
                if r.id == id {
                    return;
                }
                let sep = separation(a, &shapes[r.shape as usize], d);
                if sep[0] <= gap && sep[1] <= gap && sep[2] <= gap {
                    let uj = upos[r.id as usize];
                    list.push(Nb {
                        j: r.id,
                        shape: r.shape as u16,
                        rev: NO_REV,
                        sx: d[0] - (uj[0] - ui[0]),
                        sy: d[1] - (uj[1] - ui[1]),
                    });
                }
            });
        }
        // The lists are symmetric: `j` (at a shift) is in `i`'s list exactly when `i`
        // (at the opposite shift) is in `j`'s. So the back entries of the old list are
        // where its hints say (checked; else found by a scan), a new neighbour's list
        // has no back entry and gets one without a scan, and a neighbour that left has
        // its back entry removed. Old entries by particle: `old_at[j]` is the place of
        // `j` in `old` (`MANY` for a particle listed at several periodic shifts, then
        // looked for in `old` by key), valid when `old_seen[j]` is this rebuild's stamp.
        const MANY: u32 = u32::MAX;
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.old_seen.fill(0);
            self.stamp = 1;
        }
        let stamp = self.stamp;
        for (o, nb) in old.iter().enumerate() {
            let j = nb.j as usize;
            if self.old_seen[j] == stamp {
                self.old_at[j] = MANY;
            } else {
                self.old_seen[j] = stamp;
                self.old_at[j] = o as u32;
            }
        }
        // The new list is the old one with the neighbours that left taken out and the
        // new ones put in: a neighbour that stays keeps its place, so its back entry
        // (whose hint points at that place) is not touched. Most neighbours stay, and
        // each touch of another list is a cache miss.
        let mut kept = std::mem::take(&mut self.kept);
        kept.clear();
        kept.resize(old.len(), false);
        let mut fresh = std::mem::take(&mut self.fresh);
        fresh.clear();
        for nb in &list {
            let j = nb.j as usize;
            let o = if self.old_seen[j] != stamp {
                None
            } else if self.old_at[j] != MANY {
                let o = self.old_at[j] as usize;
                (old[o].key() == nb.key()).then_some(o)
            } else {
                old.iter().position(|e| e.key() == nb.key())
            };
            match o {
                Some(o) => kept[o] = true,
                None => fresh.push(*nb),
            }
        }
        // Neighbours that left: remove `i`'s back entry from their lists.
        for (o, nb) in old.iter().enumerate() {
            if !kept[o] {
                self.remove_entry(nb.j as usize, nb.back(i, s, NO_REV).key(), nb.rev);
            }
        }
        // New neighbours: into the places of those that left, then at the end; each
        // gets a back entry at the end of its list.
        let mut holes = (0..old.len()).filter(|&o| !kept[o]).collect::<Vec<_>>();
        holes.reverse();
        for nb in fresh.drain(..) {
            let j = nb.j as usize;
            let q = holes.pop().unwrap_or(old.len());
            let back = nb.back(i, s, rev_of(q));
            let other = &mut self.nbrs[j];
            debug_assert!(
                !other.iter().any(|e| e.key() == back.key()),
                "lists of {i} and {j} are not symmetric"
            );
            other.push(back);
            let entry = Nb {
                rev: rev_of(other.len() - 1),
                ..nb
            };
            if other.len() > 2 * self.nbr_base[j] + 32 {
                self.pending.push(j as u32);
            }
            if q == old.len() {
                old.push(entry);
            } else {
                old[q] = entry;
            }
        }
        // More left than came: close the places left, the highest first (so the last
        // entry, which moves into the place, is never a place still to close), and
        // point the moved entry's back entry at its new place.
        for &q in &holes {
            old.swap_remove(q);
            if let Some(&m) = old.get(q) {
                // (`m.j != i`: the query leaves `i`'s own images out.)
                let j = m.j as usize;
                let key = m.back(i, s, NO_REV).key();
                let b =
                    find_entry(&self.nbrs[j], key, m.rev).expect("neighbour lists are symmetric");
                self.nbrs[j][b].rev = rev_of(q);
                old[q].rev = rev_of(b);
            }
        }
        self.kept = kept;
        self.fresh = fresh;
        self.nbr_base[i] = old.len();
        self.nbrs[i] = old;
        self.spare_list = list;
    }

    /// Remove the entry of key `key` from particle `j`'s list (it is there: the lists
    /// are symmetric), looked for at `hint` first; the last entry takes its place, and
    /// the back entry of the moved one gets the new place as its hint.
    fn remove_entry(&mut self, j: usize, key: u128, hint: u16) {
        let list = &mut self.nbrs[j];
        let q = find_entry(list, key, hint).expect("neighbour lists are symmetric");
        list.swap_remove(q);
        if let Some(&m) = list.get(q) {
            // `m` moved from the end to `q`: its back entry, in `m.j`'s list, points there.
            let key = m.back(j, self.shape_of[j], NO_REV).key();
            if let Some(e) = self.nbrs[m.j as usize].get_mut(m.rev as usize) {
                if e.key() == key {
                    e.rev = rev_of(q);
                }
            }
        }
    }

    /// Ask the memory system for the start of particle `i`'s neighbour list, which a
    /// later contact analysis reads (no effect on results).
    #[inline(always)]
    pub(super) fn prefetch_list(&self, i: usize) {
        crate::engine::sys::prefetch(&self.nbrs[i], 4);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::bed::paper_spec;
    use crate::engine::PackParams;

    /// The neighbour lists stay symmetric through rebuilds, periodic images included (a
    /// box narrow enough that a grain meets two images of another), and every entry's
    /// key appears once; on one worker and on two, whose rebuilds come after the moves
    /// (with debug assertions, as `cargo test` runs: without them `PAR_MIN` puts beds
    /// this small on one worker).
    #[test]
    fn neighbour_lists_stay_symmetric() {
        let spec = paper_spec([14, 14, 60], &[(4, 6), (2, 20), (1, 30)]);
        for threads in [1, 2] {
            let params = PackParams {
                seed: 3,
                threads,
                ..Default::default()
            };
            let mut bed = Bed::from_rsa(&params, &spec).unwrap();
            let (mut rebuilds, mut multi) = (0usize, false);
            for _ in 0..400 {
                let before: Vec<[i32; 3]> = bed.anchor.clone();
                bed.step();
                rebuilds += before
                    .iter()
                    .zip(&bed.anchor)
                    .filter(|(a, b)| a != b)
                    .count();
                for (i, list) in bed.nbrs.iter().enumerate() {
                    let mut keys: Vec<u128> = list.iter().map(Nb::key).collect();
                    keys.sort_unstable();
                    let n = keys.len();
                    keys.dedup();
                    assert_eq!(keys.len(), n, "list of {i} holds a key twice");
                    for nb in list {
                        let back = nb.back(i, bed.shape_of[i], NO_REV).key();
                        let count = bed.nbrs[nb.j as usize]
                            .iter()
                            .filter(|e| e.key() == back)
                            .count();
                        assert_eq!(count, 1, "{i} lists {} but not back", nb.j);
                        multi |= list.iter().filter(|e| e.j == nb.j).count() > 1;
                    }
                }
            }
            assert!(rebuilds > 100, "{rebuilds} rebuilds");
            assert!(multi, "no grain listed another at two periodic shifts");
        }
    }
}
