//! Neighbour search: a cell list builds a Verlet list with a skin (Verlet 1967; Allen & Tildesley,
//! *Computer Simulation of Liquids*, §5.3).
//!
//! Pairs (i, j) with |x_i − x_j| < r_i + r_j + s (skin s) are stored once (half list, j > i in
//! storage order) in compressed rows: the partners of i are `j[start[i]..start[i+1]]`, ascending.
//! The list stays valid until some particle has moved more than s/2 since the build, because two
//! particles then close their gap by at most s. A transposed index (`t_start`, `t_slot`) lists for
//! every j the slots (i, j) with i < j in ascending i, so per-particle force sums can be gathered in
//! a fixed order whatever the number of threads.
//!
//! The cell grid (cells at least 2 r_max + s wide) is also what spatial sorting uses: storing
//! particles in cell order keeps neighbours close in memory.

use crate::particles::Vec3;

/// A uniform grid of cells over the particles' bounding box, filled by counting sort.
#[derive(Debug, Clone, Default)]
pub struct CellGrid {
    /// Lower corner of the grid, m.
    pub origin: Vec3,
    /// Cell edge, m.
    pub cell: f64,
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Particles of cell c are `items[cell_start[c]..cell_start[c+1]]` (ascending index).
    pub cell_start: Vec<u32>,
    /// Particle indices sorted by cell (stable).
    pub items: Vec<u32>,
    /// Cell of each particle.
    pub cell_of: Vec<u32>,
}

impl CellGrid {
    /// Builds a grid with cells at least `min_cell` wide over `pos`. The cell is enlarged when the
    /// bounding box would need more than ~8 cells per particle (sparse scenes stay cheap).
    ///
    /// Non-finite positions do not enter the bounding box (an infinite extent would never fit in
    /// a finite number of cells); such particles are put in the first or last cell along each
    /// axis, where they match nothing (every distance to them compares false).
    pub fn build(pos: &[Vec3], min_cell: f64) -> Self {
        let n = pos.len();
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for p in pos {
            if p.iter().all(|c| c.is_finite()) {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
        }
        if lo.x > hi.x {
            // No particle, or none with a finite position.
            lo = Vec3::zeros();
            hi = Vec3::zeros();
        }
        let min_cell = if min_cell.is_finite() && min_cell > 0.0 {
            min_cell
        } else {
            f64::MIN_POSITIVE
        };
        let extent = hi - lo;
        let max_cells = (8 * n + 64) as f64;
        let mut cell = min_cell;
        let count = |cell: f64| -> [usize; 3] {
            let d = |e: f64| ((e / cell).floor() as usize).saturating_add(1);
            [d(extent.x), d(extent.y), d(extent.z)]
        };
        let mut dims = count(cell);
        if !extent.iter().all(|e| e.is_finite()) {
            // Finite positions near ±f64::MAX: one cell holds everything.
            cell = f64::MAX;
            dims = [1, 1, 1];
        }
        while (dims[0] as f64) * (dims[1] as f64) * (dims[2] as f64) > max_cells {
            let total = (dims[0] as f64) * (dims[1] as f64) * (dims[2] as f64);
            cell *= (total / max_cells).cbrt().max(1.01);
            dims = count(cell);
        }
        let ncell = dims[0] * dims[1] * dims[2];
        let inv = 1.0 / cell;
        let cell_of: Vec<u32> = pos
            .iter()
            .map(|p| {
                let c = (p - lo) * inv;
                let ix = (c.x as usize).min(dims[0] - 1);
                let iy = (c.y as usize).min(dims[1] - 1);
                let iz = (c.z as usize).min(dims[2] - 1);
                (ix + dims[0] * (iy + dims[1] * iz)) as u32
            })
            .collect();
        let mut cell_start = vec![0u32; ncell + 1];
        for &c in &cell_of {
            cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            cell_start[c + 1] += cell_start[c];
        }
        let mut fill = cell_start.clone();
        let mut items = vec![0u32; n];
        for (i, &c) in cell_of.iter().enumerate() {
            items[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        CellGrid {
            origin: lo,
            cell,
            dims,
            cell_start,
            items,
            cell_of,
        }
    }

    /// Cell coordinates of cell index `c`.
    #[inline]
    fn coords(&self, c: u32) -> [usize; 3] {
        let c = c as usize;
        let nx = self.dims[0];
        let ny = self.dims[1];
        [c % nx, (c / nx) % ny, c / (nx * ny)]
    }

    /// Calls `f` with the items of the (up to) 3×3×3 cells around particle `i`'s cell, one
    /// slice per (y, z) row: the cells x−1..x+1 of a row are contiguous in `items`.
    #[inline]
    pub(crate) fn for_each_near(&self, i: usize, mut f: impl FnMut(&[u32])) {
        let [cx, cy, cz] = self.coords(self.cell_of[i]);
        let range = |c: usize, d: usize| c.saturating_sub(1)..=(c + 1).min(d - 1);
        let xr = range(cx, self.dims[0]);
        for iz in range(cz, self.dims[2]) {
            for iy in range(cy, self.dims[1]) {
                let base = self.dims[0] * (iy + self.dims[1] * iz);
                let a = self.cell_start[base + xr.start()] as usize;
                let b = self.cell_start[base + xr.end() + 1] as usize;
                f(&self.items[a..b]);
            }
        }
    }
}

/// Half Verlet list in compressed rows plus its transpose.
#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    /// Row offsets, length n + 1.
    pub start: Vec<u32>,
    /// Partner of each slot (storage index, > row index).
    pub j: Vec<u32>,
    /// Row (storage index i) of each slot.
    pub row: Vec<u32>,
    /// Transposed row offsets, length n + 1.
    pub t_start: Vec<u32>,
    /// Slots (i, j) with this particle as j, ascending in i.
    pub t_slot: Vec<u32>,
    /// The particle j of each transposed entry.
    pub t_col: Vec<u32>,
    /// Skin used for the build, m.
    pub skin: f64,
}

impl NeighborList {
    /// Number of stored pairs.
    pub fn len(&self) -> usize {
        self.j.len()
    }

    /// Whether no pairs are stored.
    pub fn is_empty(&self) -> bool {
        self.j.is_empty()
    }

    /// Row index i of every slot (for iteration over pairs).
    pub fn rows(&self) -> impl Iterator<Item = (usize, std::ops::Range<usize>)> + '_ {
        (0..self.start.len().saturating_sub(1))
            .map(|i| (i, self.start[i] as usize..self.start[i + 1] as usize))
    }

    /// Builds the list for `pos`/`radius` with skin `skin` over `grid`.
    pub fn build(pos: &[Vec3], radius: &[f64], skin: f64, grid: &CellGrid) -> Self {
        let n = pos.len();
        let mut start = Vec::with_capacity(n + 1);
        let mut j = Vec::with_capacity(8 * n);
        start.push(0u32);
        let mut row: Vec<u32> = Vec::with_capacity(64);
        for i in 0..n {
            row.clear();
            let xi = pos[i];
            let ri = radius[i] + skin;
            grid.for_each_near(i, |items| {
                for &jj in items {
                    if (jj as usize) <= i {
                        continue;
                    }
                    let cut = ri + radius[jj as usize];
                    if (xi - pos[jj as usize]).norm_squared() < cut * cut {
                        row.push(jj);
                    }
                }
            });
            row.sort_unstable();
            j.extend_from_slice(&row);
            start.push(j.len() as u32);
        }
        // The list lives until the next rebuild: give back the reserve.
        j.shrink_to_fit();
        let mut slot_row = Vec::with_capacity(j.len());
        for i in 0..n {
            slot_row.resize(start[i + 1] as usize, i as u32);
        }
        let mut list = NeighborList {
            start,
            j,
            row: slot_row,
            t_start: Vec::new(),
            t_slot: Vec::new(),
            t_col: Vec::new(),
            skin,
        };
        list.build_transpose(n);
        list
    }

    /// Replaces every pair of particle `k` by those of its new position: `lower` lists the
    /// particles i < k and `upper` the particles j > k that k is now within reach of, both
    /// ascending. When only k has moved since the build (a re-inserted sphere, whose reference
    /// position is its new one), the result is the list a build would give, slot for slot. The
    /// rows that change are k's, those that held k and those that get it; the others are copied
    /// in runs. Returns where the slots went ([`SlotEdit`]), for the arrays kept per slot.
    /// O(pairs), streaming, against a build's O(particles × cell neighbours) search.
    pub fn replace_particle(&mut self, k: usize, lower: &[u32], upper: &[u32]) -> SlotEdit {
        let n = self.start.len().saturating_sub(1);
        assert!(k < n, "particle {k} is not in a list of {n}");
        debug_assert!(lower.windows(2).all(|w| w[0] < w[1]) && lower.last() < Some(&(k as u32)));
        debug_assert!(
            upper.windows(2).all(|w| w[0] < w[1])
                && upper.iter().all(|&j| j as usize > k && (j as usize) < n)
        );
        let k32 = k as u32;
        // The rows that change, ascending: those with k as a partner now, those that get it, k.
        let mut rows: Vec<u32> = self.t_slot
            [self.t_start[k] as usize..self.t_start[k + 1] as usize]
            .iter()
            .map(|&s| self.row[s as usize])
            .chain(lower.iter().copied())
            .chain(std::iter::once(k32))
            .collect();
        rows.sort_unstable();
        rows.dedup();
        let mut start = Vec::with_capacity(n + 1);
        let mut j = Vec::with_capacity(self.j.len() + lower.len() + upper.len());
        let mut edit = SlotEdit::default();
        start.push(0u32);
        let mut copied = 0usize;
        for &r in &rows {
            let r = r as usize;
            self.copy_rows(copied..r, &mut start, &mut j, &mut edit);
            if r == k {
                j.extend_from_slice(upper);
            } else {
                let mut placed = lower.binary_search(&(r as u32)).is_err();
                for s in self.start[r] as usize..self.start[r + 1] as usize {
                    let jj = self.j[s];
                    if jj == k32 {
                        continue;
                    }
                    if !placed && jj > k32 {
                        j.push(k32);
                        placed = true;
                    }
                    edit.keep(j.len(), s, 1);
                    j.push(jj);
                }
                if !placed {
                    j.push(k32);
                }
            }
            start.push(j.len() as u32);
            copied = r + 1;
        }
        self.copy_rows(copied..n, &mut start, &mut j, &mut edit);
        edit.len = j.len();
        let mut slot_row = Vec::with_capacity(j.len());
        for i in 0..n {
            slot_row.resize(start[i + 1] as usize, i as u32);
        }
        self.start = start;
        self.j = j;
        self.row = slot_row;
        self.build_transpose(n);
        edit
    }

    /// Appends rows `rows` unchanged to an edited list being built (their slots as one run).
    fn copy_rows(
        &self,
        rows: std::ops::Range<usize>,
        start: &mut Vec<u32>,
        j: &mut Vec<u32>,
        edit: &mut SlotEdit,
    ) {
        let (a, b) = (
            self.start[rows.start] as usize,
            self.start[rows.end] as usize,
        );
        let base = j.len();
        edit.keep(base, a, b - a);
        j.extend_from_slice(&self.j[a..b]);
        start.extend(
            self.start[rows.start + 1..=rows.end]
                .iter()
                .map(|&e| (e as usize - a + base) as u32),
        );
    }

    fn build_transpose(&mut self, n: usize) {
        let mut t_start = vec![0u32; n + 1];
        for &jj in &self.j {
            t_start[jj as usize + 1] += 1;
        }
        for k in 0..n {
            t_start[k + 1] += t_start[k];
        }
        let mut fill = t_start.clone();
        let mut t_slot = vec![0u32; self.j.len()];
        // Rows in ascending i, so each column's slots come out ascending in i.
        for (slot, &jj) in self.j.iter().enumerate() {
            t_slot[fill[jj as usize] as usize] = slot as u32;
            fill[jj as usize] += 1;
        }
        self.t_col = (0..n)
            .flat_map(|k| std::iter::repeat_n(k as u32, (t_start[k + 1] - t_start[k]) as usize))
            .collect();
        self.t_start = t_start;
        self.t_slot = t_slot;
    }
}

/// Where the slots of an edited list came from ([`NeighborList::replace_particle`]): runs of old
/// slots, each copied whole to a new position; every other new slot is a new pair.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SlotEdit {
    /// (first new slot, first old slot, length) of each run, ascending.
    runs: Vec<(usize, usize, usize)>,
    /// Slots after the edit.
    len: usize,
}

impl SlotEdit {
    /// Records that old slots `old..old + len` are now at `new..new + len`.
    fn keep(&mut self, new: usize, old: usize, len: usize) {
        if len == 0 {
            return;
        }
        match self.runs.last_mut() {
            Some((n, o, l)) if *n + *l == new && *o + *l == old => *l += len,
            _ => self.runs.push((new, old, len)),
        }
    }

    /// Slots after the edit.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the edited list has no slots.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// `old` (one value per old slot) carried to the new slots; a new pair's slot gets `fresh`.
    pub fn apply<T: Copy>(&self, old: &[T], fresh: T) -> Vec<T> {
        let mut out = vec![fresh; self.len];
        for &(n, o, l) in &self.runs {
            out[n..n + l].copy_from_slice(&old[o..o + l]);
        }
        out
    }

    /// The slots of new pairs, ascending.
    pub fn fresh_slots(&self) -> impl Iterator<Item = usize> + '_ {
        let ends = self.runs.iter().map(|&(n, _, l)| (n, n + l));
        let mut at = 0usize;
        ends.chain(std::iter::once((self.len, self.len)))
            .flat_map(move |(a, b)| {
                let gap = at..a;
                at = b;
                gap
            })
    }
}

/// The particles within reach of particle `k` (|x_i − x_k| < r_i + r_k + skin), split into those
/// before it in storage and those after it, both ascending: the partners a build would give `k`,
/// by the build's own test and rounding ((r_lower + skin) + r_upper, compared squared). A linear
/// scan, for re-inserting one sphere into a list ([`NeighborList::replace_particle`]).
pub fn partners_of(pos: &[Vec3], radius: &[f64], skin: f64, k: usize) -> (Vec<u32>, Vec<u32>) {
    let (xk, rk) = (pos[k], radius[k]);
    let lower = (0..k)
        .filter(|&i| {
            let cut = (radius[i] + skin) + rk;
            (pos[i] - xk).norm_squared() < cut * cut
        })
        .map(|i| i as u32)
        .collect();
    let rks = rk + skin;
    let upper = (k + 1..pos.len())
        .filter(|&j| {
            let cut = rks + radius[j];
            (xk - pos[j]).norm_squared() < cut * cut
        })
        .map(|j| j as u32)
        .collect();
    (lower, upper)
}

/// All pairs closer than r_i + r_j + skin by brute force (for tests and tiny scenes).
pub fn brute_force_pairs(pos: &[Vec3], radius: &[f64], skin: f64) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let cut = radius[i] + radius[j] + skin;
            if (pos[i] - pos[j]).norm_squared() < cut * cut {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}

/// Counters of the broad phase.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BroadPhaseStats {
    /// Neighbour-list builds.
    pub rebuilds: u64,
    /// Spatial re-sorts of storage.
    pub sorts: u64,
    /// Pairs in the current list.
    pub pairs: usize,
}
