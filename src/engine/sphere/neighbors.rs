//! Verlet neighbour lists with a skin, built from linked cells, stored as CSR (one contiguous
//! run of pairs per owner), with per-pair contact history carried across rebuilds.
//!
//! Each pair is stored once, by its *owner*: the larger sphere, or the lower particle id between
//! equal spheres (ids, not indices, so that ownership survives the spatial re-sorting). So an owner searches only partners no larger than itself, within
//! 2 r_i + skin; with cells of size 2 r_min + skin a small sphere searches its 27 cells and a
//! large one a wider cube, which keeps polydisperse beds cheap. Lists are sorted by partner,
//! so the history of a pair that survives a rebuild is found by a merge.

use crate::math::V3;
use rayon::prelude::*;

/// Owners per parallel block (fixed, so results never depend on the thread count).
pub const BLOCK: usize = 256;

/// Splits `s` into the consecutive pieces between the boundaries `starts` (the first 0, the last
/// `s.len()`).
pub fn split_at_ends<'a, T>(mut s: &'a mut [T], starts: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(starts.len().saturating_sub(1));
    for w in starts.windows(2) {
        let (a, b) = s.split_at_mut(w[1] - w[0]);
        out.push(a);
        s = b;
    }
    out
}

/// First particle of each block of [`BLOCK`] owners, then `n`: the fixed blocks every
/// parallel pass over particles splits at.
pub fn block_starts(n: usize) -> Vec<usize> {
    (0..=n.div_ceil(BLOCK)).map(|b| (b * BLOCK).min(n)).collect()
}

/// One block of owners' pairs from a build: each owner's count of listed partners, the
/// partners, and the (owner, partner) pairs set aside.
type BlockPairs = (Vec<u32>, Vec<u32>, Vec<(u32, u32)>);

/// Half Verlet lists with history.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct PairLists {
    /// `start[i]..start[i + 1]` are the pairs owned by particle i.
    pub start: Vec<u32>,
    /// Partner of each pair.
    pub j: Vec<u32>,
    /// Accumulated tangential displacement of each pair, m (zero when not in contact).
    pub xi: Vec<[f64; 3]>,
    /// Accumulated relative rolling rotation, rad (EPSD only; empty otherwise).
    pub theta: Vec<[f64; 3]>,
    /// For each particle, the pairs in which it is the partner (CSR like `start`).
    pub rev_start: Vec<u32>,
    /// Pair indices, grouped by partner.
    pub rev_pair: Vec<u32>,
    /// Whether each pair was in contact at the last force evaluation.
    pub active: Vec<bool>,
    /// Whether EPSD history is kept.
    pub with_theta: bool,
}

impl PairLists {
    /// Empty lists for `n` particles.
    pub fn new(n: usize, with_theta: bool) -> PairLists {
        PairLists { start: vec![0; n + 1], rev_start: vec![0; n + 1], with_theta, ..Default::default() }
    }

    /// Number of stored pairs.
    pub fn len(&self) -> usize {
        self.j.len()
    }

    /// Whether no pairs are stored.
    pub fn is_empty(&self) -> bool {
        self.j.is_empty()
    }

    /// Bytes held, for memory reports.
    pub fn bytes(&self) -> usize {
        self.start.capacity() * 4
            + self.j.capacity() * 4
            + self.xi.capacity() * 24
            + self.theta.capacity() * 24
            + self.rev_start.capacity() * 4
            + self.rev_pair.capacity() * 4
    }

    /// Rebuilds the lists for positions `x` and radii `r`, keeping the history of every pair
    /// that persists.
    pub fn rebuild(&mut self, x: &[V3], r: &[f64], id: &[u64], skin_m: f64) {
        let aside = self.rebuild_keeping(x, r, id, skin_m, |_, _| false);
        debug_assert!(aside.is_empty());
    }

    /// [`PairLists::rebuild`], leaving out of the lists the pairs (owner, partner) for which
    /// `aside` holds, which it returns instead, owners ascending and each owner's partners
    /// ascending: pairs another table keeps (the rapier engine's pairs of two hulls), so the
    /// lists hold no springs for them.
    pub fn rebuild_keeping<F>(&mut self, x: &[V3], r: &[f64], id: &[u64], skin_m: f64, aside: F) -> Vec<(u32, u32)>
    where
        F: Fn(usize, usize) -> bool + Sync,
    {
        let n = x.len();
        let grid = Grid::new(x, r, skin_m);
        let blocks: Vec<BlockPairs> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let (lo, hi) = (b * BLOCK, ((b + 1) * BLOCK).min(n));
                let mut counts = Vec::with_capacity(hi - lo);
                let mut js = Vec::with_capacity((hi - lo) * 8);
                let mut set = vec![];
                for i in lo..hi {
                    let before = js.len();
                    grid.partners(i, x, r, id, skin_m, &mut js);
                    js[before..].sort_unstable();
                    let mut kept = before;
                    for k in before..js.len() {
                        let jj = js[k];
                        if aside(i, jj as usize) {
                            set.push((i as u32, jj));
                        } else {
                            js[kept] = jj;
                            kept += 1;
                        }
                    }
                    js.truncate(kept);
                    counts.push((js.len() - before) as u32);
                }
                (counts, js, set)
            })
            .collect();
        let mut set = Vec::with_capacity(blocks.iter().map(|b| b.2.len()).sum());
        let mut start = Vec::with_capacity(n + 1);
        start.push(0u32);
        let mut j = Vec::with_capacity(blocks.iter().map(|b| b.1.len()).sum());
        for (counts, js, block_set) in blocks {
            for c in counts {
                start.push(start.last().copied().unwrap_or(0) + c);
            }
            j.extend_from_slice(&js);
            set.extend_from_slice(&block_set);
        }
        let (xi, theta, active) = self.carry_history(&start, &j);
        self.start = start;
        self.j = j;
        self.xi = xi;
        self.theta = theta;
        self.active = active;
        self.build_reverse(n);
        set
    }

    /// Renumbers particles: `order[new] = old`, `inv[old] = new`. Each owner keeps its pairs
    /// (ownership is by id), re-sorted by the partners' new indices.
    pub fn permute(&mut self, order: &[u32], inv: &[u32]) {
        // Sized exactly: the lists keep every pair, and growth by doubling would hold up to
        // twice their size beside the old lists.
        let mut out = Rebuilt::with_capacity(order.len() + 1, self.j.len(), self.with_theta);
        let mut tmp: Vec<(u32, usize)> = vec![];
        for &old in order {
            let (a, b) = (self.start[old as usize] as usize, self.start[old as usize + 1] as usize);
            tmp.clear();
            tmp.extend((a..b).map(|p| (inv[self.j[p] as usize], p)));
            tmp.sort_unstable();
            for &(nj, p) in &tmp {
                out.copy_pair(self, p, nj);
            }
            out.end_owner();
        }
        out.install(self);
    }

    /// History for new lists, copied from the current lists where a pair persists.
    fn carry_history(&self, start: &[u32], j: &[u32]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<bool>) {
        let n_old = self.start.len().saturating_sub(1);
        let mut xi = vec![[0.0; 3]; j.len()];
        let mut active = vec![false; j.len()];
        let mut theta = if self.with_theta { vec![[0.0; 3]; j.len()] } else { Vec::new() };
        for i in 0..(start.len() - 1).min(n_old) {
            let (mut a, a_end) = (self.start[i] as usize, self.start[i + 1] as usize);
            let (mut b, b_end) = (start[i] as usize, start[i + 1] as usize);
            while a < a_end && b < b_end {
                match self.j[a].cmp(&j[b]) {
                    std::cmp::Ordering::Less => a += 1,
                    std::cmp::Ordering::Greater => b += 1,
                    std::cmp::Ordering::Equal => {
                        xi[b] = self.xi[a];
                        active[b] = self.active[a];
                        if self.with_theta {
                            theta[b] = self.theta[a];
                        }
                        a += 1;
                        b += 1;
                    }
                }
            }
        }
        (xi, theta, active)
    }

    fn build_reverse(&mut self, n: usize) {
        let mut counts = vec![0u32; n + 1];
        for &jj in &self.j {
            counts[jj as usize + 1] += 1;
        }
        for k in 0..n {
            counts[k + 1] += counts[k];
        }
        let mut fill = counts.clone();
        let mut rev = vec![0u32; self.j.len()];
        // Pairs are visited in index order, so each partner's run is in pair order.
        for (p, &jj) in self.j.iter().enumerate() {
            let slot = &mut fill[jj as usize];
            rev[*slot as usize] = p as u32;
            *slot += 1;
        }
        self.rev_start = counts;
        self.rev_pair = rev;
    }

    /// Adds empty lists for `k` particles appended at the end.
    pub fn grow(&mut self, k: usize) {
        let last = self.start.last().copied().unwrap_or(0);
        self.start.extend(std::iter::repeat_n(last, k));
        let n = self.start.len() - 1;
        self.build_reverse(n);
    }

    /// Applies a compaction: `map[old] = Some(new)` or `None` for removed particles. New
    /// indices must keep the old order, so each list stays sorted, and every owner and pair
    /// moves to a position at or before its own: the lists compact in place, as the particle
    /// columns do, with no second copy (a discharge removes particles every few steps from a
    /// full bed, when the lists are at their largest).
    pub fn compact(&mut self, map: &[Option<u32>]) {
        let last = self.start.last().copied().unwrap_or(0);
        self.start.resize(self.start.len().max(map.len() + 1), last);
        let (mut owners, mut w) = (0usize, 0usize);
        let mut lo = self.start[0] as usize;
        for (old, m) in map.iter().enumerate() {
            // Read before any write: writes go to owner `owners` <= `old` and pair `w` <= `p`.
            let hi = self.start[old + 1] as usize;
            if m.is_some() {
                self.start[owners] = w as u32;
                for p in lo..hi {
                    if let Some(nj) = map[self.j[p] as usize] {
                        self.j[w] = nj;
                        self.xi[w] = self.xi[p];
                        self.active[w] = self.active[p];
                        if self.with_theta {
                            self.theta[w] = self.theta[p];
                        }
                        w += 1;
                    }
                }
                owners += 1;
            }
            lo = hi;
        }
        self.start[owners] = w as u32;
        self.start.truncate(owners + 1);
        self.j.truncate(w);
        self.xi.truncate(w);
        self.active.truncate(w);
        if self.with_theta {
            self.theta.truncate(w);
        }
        self.build_reverse(owners);
    }
}

/// New lists assembled owner by owner from pairs of existing lists (renumbering, compaction).
#[derive(Default)]
struct Rebuilt {
    start: Vec<u32>,
    j: Vec<u32>,
    xi: Vec<[f64; 3]>,
    theta: Vec<[f64; 3]>,
    active: Vec<bool>,
}

impl Rebuilt {
    /// Empty lists with room for `owners + 1` starts and `pairs` pairs (rolling springs too
    /// when `theta`).
    fn with_capacity(owners: usize, pairs: usize, theta: bool) -> Rebuilt {
        Rebuilt {
            start: Vec::with_capacity(owners),
            j: Vec::with_capacity(pairs),
            xi: Vec::with_capacity(pairs),
            theta: Vec::with_capacity(if theta { pairs } else { 0 }),
            active: Vec::with_capacity(pairs),
        }
    }

    /// Appends pair `p` of `src` to the current owner, with partner index `nj`.
    fn copy_pair(&mut self, src: &PairLists, p: usize, nj: u32) {
        self.j.push(nj);
        self.xi.push(src.xi[p]);
        self.active.push(src.active[p]);
        if src.with_theta {
            self.theta.push(src.theta[p]);
        }
    }

    /// Closes the current owner's run.
    fn end_owner(&mut self) {
        if self.start.is_empty() {
            self.start.push(0);
        }
        self.start.push(self.j.len() as u32);
    }

    /// Replaces the lists of `dst` and rebuilds its reverse index.
    fn install(mut self, dst: &mut PairLists) {
        if self.start.is_empty() {
            self.start.push(0);
        }
        let n = self.start.len() - 1;
        dst.start = self.start;
        dst.j = self.j;
        dst.xi = self.xi;
        dst.theta = self.theta;
        dst.active = self.active;
        dst.build_reverse(n);
    }
}

/// A spatial order of the particles (by linked cell, z slowest), for cache locality:
/// `order[new] = old`. Ties keep the current order, so the result is deterministic.
pub fn spatial_order(x: &[V3], r: &[f64], skin_m: f64) -> Vec<u32> {
    let grid = Grid::new(x, r, skin_m);
    let mut keyed: Vec<(usize, u32)> =
        x.iter().enumerate().map(|(i, p)| (Grid::cell_of(&grid.lo, grid.h, &grid.dims, p), i as u32)).collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// Linked cells over the particles' bounding box.
struct Grid {
    lo: V3,
    h: f64,
    dims: [usize; 3],
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
}

impl Grid {
    fn new(x: &[V3], r: &[f64], skin_m: f64) -> Grid {
        let r_min = r.iter().copied().fold(f64::INFINITY, f64::min);
        let mut lo = V3::repeat(f64::INFINITY);
        let mut hi = V3::repeat(f64::NEG_INFINITY);
        for p in x {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if x.is_empty() {
            lo = V3::zeros();
            hi = V3::zeros();
        }
        let mut h = (2.0 * r_min + skin_m).max(1e-12);
        let cap = (4 * x.len() + 1000) as f64;
        let ext = hi - lo;
        let count = |h: f64| (0..3).map(|k| (ext[k] / h).floor() + 1.0).product::<f64>();
        if count(h) > cap {
            h *= (count(h) / cap).cbrt();
            while count(h) > cap {
                h *= 1.1;
            }
        }
        let dims = [0, 1, 2].map(|k| (ext[k] / h).floor() as usize + 1);
        let ncell = dims[0] * dims[1] * dims[2];
        let mut cell_start = vec![0u32; ncell + 1];
        let cells: Vec<usize> = x.iter().map(|p| Self::cell_of(&lo, h, &dims, p)).collect();
        for &c in &cells {
            cell_start[c + 1] += 1;
        }
        for c in 0..ncell {
            cell_start[c + 1] += cell_start[c];
        }
        let mut fill = cell_start.clone();
        let mut cell_items = vec![0u32; x.len()];
        for (i, &c) in cells.iter().enumerate() {
            cell_items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        Grid { lo, h, dims, cell_start, cell_items }
    }

    fn coords(lo: &V3, h: f64, dims: &[usize; 3], p: &V3) -> [usize; 3] {
        [0, 1, 2].map(|k| (((p[k] - lo[k]) / h).floor().max(0.0) as usize).min(dims[k] - 1))
    }

    fn cell_of(lo: &V3, h: f64, dims: &[usize; 3], p: &V3) -> usize {
        let c = Self::coords(lo, h, dims, p);
        (c[2] * dims[1] + c[1]) * dims[0] + c[0]
    }

    /// Appends the partners owned by i: j no larger than i (lower id first among equals)
    /// with centre distance below r_i + r_j + skin.
    fn partners(&self, i: usize, x: &[V3], r: &[f64], id: &[u64], skin: f64, out: &mut Vec<u32>) {
        let (xi, ri) = (x[i], r[i]);
        let k = ((2.0 * ri + skin) / self.h).ceil().max(1.0) as isize;
        let c = Self::coords(&self.lo, self.h, &self.dims, &xi);
        let rng = |d: usize, n: usize| (d as isize - k).max(0) as usize..=((d as isize + k) as usize).min(n - 1);
        for cz in rng(c[2], self.dims[2]) {
            for cy in rng(c[1], self.dims[1]) {
                let row = (cz * self.dims[1] + cy) * self.dims[0];
                let xs = rng(c[0], self.dims[0]);
                let (a, b) = (self.cell_start[row + xs.start()] as usize, self.cell_start[row + xs.end() + 1] as usize);
                for &jj in &self.cell_items[a..b] {
                    let j = jj as usize;
                    let rj = r[j];
                    if j == i || rj > ri || (rj == ri && id[j] < id[i]) {
                        continue;
                    }
                    let cut = ri + rj + skin;
                    if (x[j] - xi).norm_squared() < cut * cut {
                        out.push(jj);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(x: &[V3], r: &[f64], skin: f64) -> Vec<(u32, u32)> {
        let mut v = vec![];
        for i in 0..x.len() {
            for j in 0..x.len() {
                let owns = r[j] < r[i] || (r[j] == r[i] && j > i);
                if owns && (x[j] - x[i]).norm() < r[i] + r[j] + skin {
                    v.push((i as u32, j as u32));
                }
            }
        }
        v
    }

    #[test]
    fn lists_match_brute_force_for_a_polydisperse_cloud() {
        use rand::{Rng, SeedableRng};
        let mut g = rand_pcg::Pcg64::seed_from_u64(12345);
        let mut rnd = || g.random::<f64>();
        let n = 600;
        let x: Vec<V3> = (0..n).map(|_| V3::new(rnd(), rnd(), 0.5 * rnd()) * 0.1).collect();
        let r: Vec<f64> = (0..n).map(|i| [0.0015, 0.0045, 0.00708][i % 3]).collect();
        let mut l = PairLists::new(n, false);
        let ids: Vec<u64> = (0..n as u64).collect();
        l.rebuild(&x, &r, &ids, 0.001);
        let mut got = vec![];
        for i in 0..n {
            for p in l.start[i]..l.start[i + 1] {
                got.push((i as u32, l.j[p as usize]));
            }
        }
        assert_eq!(got, brute(&x, &r, 0.001));
        // Reverse lists index every pair once.
        let mut rev: Vec<u32> = l.rev_pair.clone();
        rev.sort_unstable();
        assert_eq!(rev, (0..l.len() as u32).collect::<Vec<_>>());
    }

    /// `n` particles of three sizes (the bed of record's radii) at random in a flat box of side
    /// `side_m`, with ids 0..n, and the generator for more.
    fn cloud(seed: u64, n: usize, side_m: f64) -> (Vec<V3>, Vec<f64>, Vec<u64>, rand_pcg::Pcg64) {
        use rand::{Rng, SeedableRng};
        let mut g = rand_pcg::Pcg64::seed_from_u64(seed);
        let x = (0..n).map(|_| V3::new(g.random(), g.random(), 0.5 * g.random::<f64>()) * side_m).collect();
        let r = (0..n).map(|i| [0.0015, 0.0045, 0.00708][i % 3]).collect();
        (x, r, (0..n as u64).collect(), g)
    }

    #[test]
    fn pairs_set_aside_and_pairs_kept_are_the_whole_lists_and_kept_springs_carry_over() {
        let n = 500;
        let (x, r, ids, _) = cloud(4242, n, 0.08);
        // Every fourth particle is set apart (the rapier engine's hulls): their pairs together.
        let apart = |i: usize, j: usize| i % 4 == 0 && j % 4 == 0;
        let mut l = PairLists::new(n, true);
        let aside = l.rebuild_keeping(&x, &r, &ids, 0.001, apart);
        let listed: Vec<(u32, u32)> = (0..n)
            .flat_map(|i| (l.start[i]..l.start[i + 1]).map(move |p| (i as u32, p)))
            .map(|(i, p)| (i, l.j[p as usize]))
            .collect();
        let all = brute(&x, &r, 0.001);
        let (want_aside, want_listed): (Vec<_>, Vec<_>) =
            all.iter().partition(|&&(i, j)| apart(i as usize, j as usize));
        assert!(want_aside.len() > 20 && want_listed.len() > 200, "{} {}", want_aside.len(), want_listed.len());
        assert_eq!((aside, listed), (want_aside, want_listed));
        assert_eq!((l.xi.len(), l.theta.len(), l.active.len(), l.rev_pair.len()), (l.len(), l.len(), l.len(), l.len()));
        // A kept pair's springs carry over a rebuild that sets the same pairs aside.
        let q = l.len() / 2;
        (l.xi[q], l.theta[q], l.active[q]) = ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], true);
        let (i, j) = ((0..n).find(|&i| l.start[i + 1] as usize > q).unwrap(), l.j[q]);
        l.rebuild_keeping(&x, &r, &ids, 0.001, apart);
        let p = (l.start[i]..l.start[i + 1]).find(|&p| l.j[p as usize] == j).unwrap() as usize;
        assert_eq!((l.xi[p], l.theta[p], l.active[p]), ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], true));
    }

    #[test]
    fn compaction_in_place_equals_copying_the_kept_pairs() {
        use rand::Rng;
        let n = 400;
        let (x, r, ids, mut g) = cloud(777, n, 0.05);
        let mut l = PairLists::new(n, true);
        l.rebuild(&x, &r, &ids, 0.001);
        for p in 0..l.len() {
            l.xi[p] = [p as f64, 1.0, 2.0];
            l.theta[p] = [0.0, p as f64, 3.0];
            l.active[p] = p % 3 == 0;
        }
        // Remove a random third, and the first and last particles.
        let mut next = 0;
        let map: Vec<Option<u32>> = (0..n)
            .map(|i| {
                (i != 0 && i != n - 1 && g.random::<f64>() > 0.33).then(|| {
                    next += 1;
                    next - 1
                })
            })
            .collect();
        let mut copied = PairLists { with_theta: true, ..Default::default() };
        let mut out = Rebuilt::default();
        for (old, m) in map.iter().enumerate() {
            if m.is_some() {
                for p in l.start[old] as usize..l.start[old + 1] as usize {
                    if let Some(nj) = map[l.j[p] as usize] {
                        out.copy_pair(&l, p, nj);
                    }
                }
                out.end_owner();
            }
        }
        out.install(&mut copied);
        l.compact(&map);
        assert!(copied.len() > 100, "the case must keep pairs: {}", copied.len());
        assert_eq!((&l.start, &l.j, &l.active), (&copied.start, &copied.j, &copied.active));
        assert_eq!((&l.xi, &l.theta), (&copied.xi, &copied.theta));
        assert_eq!((&l.rev_start, &l.rev_pair), (&copied.rev_start, &copied.rev_pair));
    }

    #[test]
    fn history_survives_rebuild_and_compaction() {
        let x = vec![V3::new(0.0, 0.0, 0.0), V3::new(0.0019, 0.0, 0.0), V3::new(0.0038, 0.0, 0.0)];
        let r = vec![0.001; 3];
        let mut l = PairLists::new(3, true);
        let ids = [0, 1, 2];
        l.rebuild(&x, &r, &ids, 0.0005);
        assert_eq!(l.j, vec![1, 2]);
        l.xi[1] = [1.0, 2.0, 3.0];
        l.rebuild(&x, &r, &ids, 0.0005);
        assert_eq!(l.xi[1], [1.0, 2.0, 3.0]);
        // Reverse the numbering: the pair (id 1, id 2) stays with owner id 1, now index 1.
        l.permute(&[2, 1, 0], &[2, 1, 0]);
        assert_eq!((l.start.clone(), l.j.clone(), l.xi[0]), (vec![0, 0, 1, 2], vec![0, 1], [1.0, 2.0, 3.0]));
        l.permute(&[2, 1, 0], &[2, 1, 0]);
        l.compact(&[None, Some(0), Some(1)]);
        assert_eq!((l.start.clone(), l.j.clone(), l.xi[0]), (vec![0, 1, 1], vec![1], [1.0, 2.0, 3.0]));
    }
}
