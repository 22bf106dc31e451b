//! Bit rows: one bit per voxel of an `n`³ level, rows along x packed into 128-bit
//! words, so that an operation moves along a whole row at once. The sign's three steps
//! run on them (`surface`, docs/design.md §5b), and the capture's weak-observation
//! filter finds its components with them (`capture::weak`).
//!
//! * **Closures** ([`close`]): the voxels reached from seeds through the voxels a mask
//!   lets in. Along a row, the voxels reached from a seed up to the end of its run of
//!   enterable voxels come from one addition (the carry runs through the run), and
//!   downwards the same on the bit-reversed row; across rows, a worklist of rows
//!   hands the reached bits to the four neighbouring rows (y ± 1, z ± 1) through the
//!   masks of what may be entered from that side. The reached set is the closure
//!   whatever the order, so it is the voxel-by-voxel flood's (and the sign's descent's).
//! * **Components** ([`components26`]): runs of set bits of each row, united
//!   (union–find) with the runs of the 26-neighbouring rows they touch (x ranges
//!   overlapping once grown by one voxel).
//!
//! Imports: nothing of the crate (the callers hand the grids in).

use rayon::prelude::*;

/// A word of a row.
pub(crate) type Word = u128;
const BITS: usize = Word::BITS as usize;

/// One bit per voxel of an `n`³ grid (x fastest); row `r = z·n + y` is `w` words,
/// bit `x` of the row in word `x / 128`, the bits past `n` clear.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RowBits {
    n: usize,
    w: usize,
    words: Vec<Word>,
}

impl RowBits {
    /// All clear.
    pub fn zeros(n: usize) -> Self {
        let w = n.div_ceil(BITS);
        Self {
            n,
            w,
            words: vec![0; w * n * n],
        }
    }

    /// Bit `i` (linear voxel index) set where `f(i)`, the planes in parallel.
    #[cfg(test)]
    pub fn from_fn(n: usize, f: impl Fn(usize) -> bool + Sync) -> Self {
        Self::from_words(n, |i0, len| {
            let mut word: Word = 0;
            for b in 0..len {
                word |= (f(i0 + b) as Word) << b;
            }
            word
        })
    }

    /// Every word from `f(i0, len)`: the bits of the `len` (at most 128) voxels from
    /// linear index `i0` on, bit `b` for voxel `i0 + b`; the planes in parallel.
    pub fn from_words(n: usize, f: impl Fn(usize, usize) -> Word + Sync) -> Self {
        let mut bits = Self::zeros(n);
        let w = bits.w;
        bits.words
            .par_chunks_mut(w * n)
            .enumerate()
            .for_each(|(z, plane)| {
                for (y, row) in plane.chunks_exact_mut(w).enumerate() {
                    let base = (z * n + y) * n;
                    for (k, word) in row.iter_mut().enumerate() {
                        let x0 = k * BITS;
                        *word = f(base + x0, BITS.min(n - x0));
                    }
                }
            });
        bits
    }

    /// Voxels per side.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Row `r` (`z·n + y`).
    #[inline]
    pub fn row(&self, r: usize) -> &[Word] {
        &self.words[r * self.w..(r + 1) * self.w]
    }

    #[inline]
    fn row_mut(&mut self, r: usize) -> &mut [Word] {
        &mut self.words[r * self.w..(r + 1) * self.w]
    }

    /// Bit `x` of row `r`.
    #[inline]
    pub fn bit(&self, r: usize, x: usize) -> bool {
        (self.words[r * self.w + x / BITS] >> (x % BITS)) & 1 == 1
    }

    /// The complement (within the grid: the bits past `n` stay clear).
    pub fn not(&self) -> Self {
        let mut out = self.clone();
        let valid = self.valid();
        for row in out.words.chunks_exact_mut(self.w) {
            for (word, v) in row.iter_mut().zip(&valid) {
                *word = !*word & v;
            }
        }
        out
    }

    /// The set bits on the grid's border (its six faces).
    pub fn border(&self) -> Self {
        let (n, w) = (self.n, self.w);
        let mut out = Self::zeros(n);
        let last = n - 1;
        for r in 0..n * n {
            let (y, z) = (r % n, r / n);
            let (src, dst) = (
                &self.words[r * w..(r + 1) * w],
                &mut out.words[r * w..(r + 1) * w],
            );
            if y == 0 || y == last || z == 0 || z == last {
                dst.copy_from_slice(src);
            } else {
                dst[0] = src[0] & 1;
                dst[last / BITS] |= src[last / BITS] & (1 << (last % BITS));
            }
        }
        out
    }

    /// The rows that hold a set bit.
    pub fn nonempty_rows(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.n * self.n).filter(|&r| self.row(r).iter().any(|&w| w != 0))
    }

    /// The smallest box holding every set bit: `(lo, hi)` inclusive, `None` when none is.
    pub fn bounds(&self) -> Option<([usize; 3], [usize; 3])> {
        let n = self.n;
        let mut b: Option<([usize; 3], [usize; 3])> = None;
        for r in self.nonempty_rows() {
            let row = self.row(r);
            let k0 = row.iter().position(|&w| w != 0).expect("a set bit");
            let k1 = row.iter().rposition(|&w| w != 0).expect("a set bit");
            let x0 = k0 * BITS + row[k0].trailing_zeros() as usize;
            let x1 = k1 * BITS + (BITS - 1 - row[k1].leading_zeros() as usize);
            let (y, z) = (r % n, r / n);
            let (lo, hi) = b.get_or_insert(([x0, y, z], [x1, y, z]));
            for (a, (l, h)) in [(x0, x1), (y, y), (z, z)].into_iter().enumerate() {
                lo[a] = lo[a].min(l);
                hi[a] = hi[a].max(h);
            }
        }
        b
    }

    /// The bits of a row that lie in the grid.
    fn valid(&self) -> Vec<Word> {
        (0..self.w)
            .map(|k| {
                let bits = BITS.min(self.n - k * BITS);
                if bits == BITS {
                    Word::MAX
                } else {
                    (1 << bits) - 1
                }
            })
            .collect()
    }

    /// The set bits of row `r` as runs `[start, end)` of x, in order.
    pub fn runs(&self, r: usize, out: &mut Vec<(u32, u32)>) {
        let row = self.row(r);
        let mut x = 0usize;
        while x < self.n {
            let (k, b) = (x / BITS, x % BITS);
            let rest = row[k] >> b;
            if rest == 0 {
                x = (k + 1) * BITS;
                continue;
            }
            let start = x + rest.trailing_zeros() as usize;
            // The run's end: the first clear bit from `start`.
            let mut end = start;
            loop {
                let (k, b) = (end / BITS, end % BITS);
                if k >= self.w {
                    break;
                }
                let ones = (!(row[k] >> b)).trailing_zeros() as usize;
                let ones = ones.min(BITS - b);
                end += ones;
                if b + ones < BITS {
                    break;
                }
            }
            let end = end.min(self.n);
            out.push((start as u32, end as u32));
            x = end + 1;
        }
    }

    /// Clears the bits `[start, end)` of row `r`.
    pub fn clear_run(&mut self, r: usize, start: usize, end: usize) {
        let row = self.row_mut(r);
        for x in start..end {
            row[x / BITS] &= !(1 << (x % BITS));
        }
    }
}

/// Bit `b` set where `hit(values[b])` (at most 128 values), in two 64-bit halves.
#[inline]
pub(crate) fn pack(values: &[f32], hit: impl Fn(f32) -> bool) -> Word {
    let mut halves = [0u64; 2];
    for (half, chunk) in halves.iter_mut().zip(values.chunks(64)) {
        for (b, &v) in chunk.iter().enumerate() {
            *half |= (hit(v) as u64) << b;
        }
    }
    halves[0] as Word | (halves[1] as Word) << 64
}

/// The low `len` bits (`len` ≤ 128).
#[inline]
pub(crate) fn low_bits(len: usize) -> Word {
    if len >= BITS {
        Word::MAX
    } else {
        (1 << len) - 1
    }
}

/// `out = s` grown within the row: upwards from each set bit of `s` while the next
/// bit is in `up` (bit x: x may be entered from x − 1), downwards while it is in `dn`
/// (bit x: x may be entered from x + 1).
#[inline]
pub(crate) fn fill_row(s: &[Word], up: &[Word], dn: &[Word], out: &mut [Word]) {
    // Upwards: adding a seed to its run of `o` carries through the run; the bits the
    // carry flipped are the run from the seed on (several seeds of a run: the seeds
    // themselves come back with `| s`).
    let mut carry = false;
    for k in 0..s.len() {
        let o = up[k] | s[k];
        let (a, c1) = o.overflowing_add(s[k]);
        let (a, c2) = a.overflowing_add(carry as Word);
        carry = c1 || c2;
        out[k] = ((a ^ o) & o) | s[k];
    }
    // Downwards: the same on the reversed row.
    let mut carry = false;
    for k in (0..s.len()).rev() {
        let (sr, o) = (s[k].reverse_bits(), (dn[k] | s[k]).reverse_bits());
        let (a, c1) = o.overflowing_add(sr);
        let (a, c2) = a.overflowing_add(carry as Word);
        carry = c1 || c2;
        out[k] |= (((a ^ o) & o) | sr).reverse_bits();
    }
}

/// What may be entered, per row: along the row (`up`, `dn` as in [`fill_row`]) and from
/// the neighbouring rows ([`Masks::enter`]).
pub(crate) trait Masks: Sync {
    /// Row `r`'s bits that may be entered from x − 1 and from x + 1.
    fn along(&self, r: usize) -> (&[Word], &[Word]);
    /// Row `r`'s bits that may be entered from the same voxel of the row at `side`
    /// (0: y − 1, 1: y + 1, 2: z − 1, 3: z + 1).
    fn enter(&self, r: usize, side: usize) -> &[Word];
}

/// One mask for everything: the voxels that may be entered from any side.
pub(crate) struct Open<'a>(pub &'a RowBits);

impl Masks for Open<'_> {
    fn along(&self, r: usize) -> (&[Word], &[Word]) {
        (self.0.row(r), self.0.row(r))
    }
    fn enter(&self, r: usize, _side: usize) -> &[Word] {
        self.0.row(r)
    }
}

/// Six masks per row, interleaved (row `r`'s mask `kind` at words `(6·r + kind)·w`):
/// `[up, dn, from y − 1, from y + 1, from z − 1, from z + 1]`.
pub(crate) struct Sided {
    w: usize,
    words: Vec<Word>,
}

impl Sided {
    /// The masks at the set bits of `at` (clear elsewhere): `f([x, y, z])` gives the
    /// voxel's six bits in the order above. The planes in parallel.
    pub fn from_fn(at: &RowBits, f: impl Fn([usize; 3]) -> [bool; 6] + Sync) -> Self {
        let (n, w) = (at.n, at.w);
        let mut words = vec![0 as Word; 6 * w * n * n];
        words
            .par_chunks_mut(6 * w * n)
            .enumerate()
            .for_each(|(z, plane)| {
                for y in 0..n {
                    let r = z * n + y;
                    for k in 0..w {
                        let mut todo = at.words[r * w + k];
                        while todo != 0 {
                            let b = todo.trailing_zeros() as usize;
                            todo &= todo - 1;
                            let bits = f([k * BITS + b, y, z]);
                            for (kind, &bit) in bits.iter().enumerate() {
                                plane[(6 * y + kind) * w + k] |= (bit as Word) << b;
                            }
                        }
                    }
                }
            });
        Self { w, words }
    }

    #[inline]
    fn mask(&self, r: usize, kind: usize) -> &[Word] {
        let at = (6 * r + kind) * self.w;
        &self.words[at..at + self.w]
    }
}

impl Masks for Sided {
    fn along(&self, r: usize) -> (&[Word], &[Word]) {
        (self.mask(r, 0), self.mask(r, 1))
    }
    fn enter(&self, r: usize, side: usize) -> &[Word] {
        self.mask(r, 2 + side)
    }
}

/// Grows `reached` to its closure under `masks`, starting from the rows `start`
/// (the rows that hold a set bit that may lead anywhere).
pub(crate) fn close(reached: &mut RowBits, start: impl Iterator<Item = usize>, masks: &impl Masks) {
    let (n, w) = (reached.n, reached.w);
    let mut queued = vec![false; n * n];
    let mut stack: Vec<u32> = Vec::new();
    let mut grown = vec![0 as Word; w];
    let mut fresh = vec![0 as Word; w];
    for r in start {
        if queued[r] {
            continue;
        }
        let (up, dn) = masks.along(r);
        fill_row(reached.row(r), up, dn, &mut grown);
        reached.row_mut(r).copy_from_slice(&grown);
        queued[r] = true;
        stack.push(r as u32);
    }
    while let Some(r) = stack.pop() {
        let r = r as usize;
        queued[r] = false;
        let (y, z) = (r % n, r / n);
        // The neighbouring rows and the side of theirs that `r` is on.
        let sides = [
            (y + 1 < n, r + 1, 0),
            (y > 0, r.wrapping_sub(1), 1),
            (z + 1 < n, r + n, 2),
            (z > 0, r.wrapping_sub(n), 3),
        ];
        for (exists, q, side) in sides {
            if !exists {
                continue;
            }
            let enter = masks.enter(q, side);
            let mut any = false;
            for k in 0..w {
                fresh[k] = reached.words[r * w + k] & enter[k] & !reached.words[q * w + k];
                any |= fresh[k] != 0;
            }
            if !any {
                continue;
            }
            let (up, dn) = masks.along(q);
            fill_row(&fresh, up, dn, &mut grown);
            let row = reached.row_mut(q);
            for k in 0..w {
                row[k] |= grown[k];
            }
            if !queued[q] {
                queued[q] = true;
                stack.push(q as u32);
            }
        }
    }
}

/// The 26-connected components of the set bits of `bits`: per component its runs
/// (`(row, start, end)`), in the order of their first run (rows in order, x in order).
pub(crate) fn components26(bits: &RowBits) -> Vec<Vec<(u32, u32, u32)>> {
    let n = bits.n;
    // Runs of every row, and where each row's start.
    let mut runs: Vec<(u32, u32)> = Vec::new();
    let mut first = Vec::with_capacity(n * n + 1);
    for r in 0..n * n {
        first.push(runs.len());
        bits.runs(r, &mut runs);
    }
    first.push(runs.len());
    let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
    fn find(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            let up = parent[parent[a as usize] as usize];
            parent[a as usize] = up;
            a = up;
        }
        a
    }
    for r in 0..n * n {
        let (y, z) = (r % n, r / n);
        // The rows before `r` among its 26-neighbours: (y − 1, z) and (y − 1..=y + 1, z − 1).
        let mut earlier = [usize::MAX; 4];
        if y > 0 {
            earlier[0] = r - 1;
        }
        if z > 0 {
            for (slot, dy) in [(1usize, -1isize), (2, 0), (3, 1)] {
                let yy = y as isize + dy;
                if (0..n as isize).contains(&yy) {
                    earlier[slot] = (z - 1) * n + yy as usize;
                }
            }
        }
        for q in earlier.into_iter().filter(|&q| q != usize::MAX) {
            // Two sorted run lists: unite the runs whose x ranges touch grown by one.
            let (mut i, mut j) = (first[r], first[q]);
            while i < first[r + 1] && j < first[q + 1] {
                let (a0, a1) = runs[i];
                let (b0, b1) = runs[j];
                if a0 <= b1 && b0 <= a1 {
                    let (ra, rb) = (find(&mut parent, i as u32), find(&mut parent, j as u32));
                    if ra != rb {
                        let (lo, hi) = (ra.min(rb), ra.max(rb));
                        parent[hi as usize] = lo;
                    }
                }
                if a1 < b1 { i += 1 } else { j += 1 }
            }
        }
    }
    // Components in the order of their first run (the root is the smallest run).
    let mut index = vec![u32::MAX; runs.len()];
    let mut out: Vec<Vec<(u32, u32, u32)>> = Vec::new();
    for r in 0..n * n {
        for i in first[r]..first[r + 1] {
            let root = find(&mut parent, i as u32) as usize;
            if index[root] == u32::MAX {
                index[root] = out.len() as u32;
                out.push(Vec::new());
            }
            let (s, e) = runs[i];
            out[index[root] as usize].push((r as u32, s, e));
        }
    }
    out
}
