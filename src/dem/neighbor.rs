//! Neighbour search: a Verlet list with a skin, built in O(N) from a cell grid.
//!
//! The list holds every pair (i, j), i < j by slot, not both fixed, whose surfaces are closer than
//! the skin: `|x_i - x_j| < r_i + r_j + skin`. It stays valid until some grain has moved more than
//! its allowance since the build, half the skin (then no pair outside the list can have come into
//! contact) or more for a grain far from everything ([`NeighborList::widen_isolated`]), so it is
//! rebuilt only then, or when grains were added or removed. Building bins the grains into
//! cubic cells of side `2 r_max + skin` and compares each grain with the 3^D cells around it.
//!
//! Each pair carries its contact state ([`PairState`]: the tangential displacement and whether it
//! touched at the last evaluation). A rebuild carries the state of every touching pair over to
//! the new list by the grains' stable ids, so contact history survives rebuilds, removals and
//! reordering of the grain arrays (when no slot changed, as in nearly every rebuild, the ids are
//! the slots, and each row takes its histories from its old self without a map). The list knows
//! nothing of the contact law.

use super::dim::{Dim, Linear};
use super::grain::Grains;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A multiplicative hasher for the carried histories' (id, id) keys (FxHash's mixing): the map
/// is only looked up, never iterated in an order that matters (every listing is sorted), so the
/// hash changes no result; SipHash cost about a fifth of a rebuild.
#[derive(Clone, Copy, Debug, Default)]
pub struct PairHasher(u64);

impl Hasher for PairHasher {
    #[inline(always)]
    fn finish(&self) -> u64 {
        self.0
    }
    #[inline(always)]
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    #[inline(always)]
    fn write_u32(&mut self, v: u32) {
        self.write_u64(v as u64);
    }
    #[inline(always)]
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

/// The most grains [`NeighborList::widen_isolated`] widens per build (each costs an O(N) scan):
/// the few in flight at once in a fed pile.
pub const MAX_WIDENED: usize = 8;

/// The carried-history map's type.
type CarryMap<T> = HashMap<(u32, u32), T, BuildHasherDefault<PairHasher>>;

/// The history of one contact, kept while the two surfaces touch.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairState<D: Dim> {
    /// Tangential displacement Psi [d] in the contact's tangent frame.
    pub psi: D::Tangent,
    /// Whether the pair overlapped at the last force evaluation.
    pub touching: bool,
}

/// A Verlet neighbour list in compressed-row form: the partners of slot i are
/// `partner[start[i]..start[i + 1]]`, each with its `state`. In 3D a row is two runs, each in
/// ascending slot order: first the partners that touched i when the list was built (`..mid[i]`),
/// then the others (`mid[i]..`). Nearly every contact outlasts a list (the bench's 3D pile has
/// ~4800 contacts and one new one every ten steps), so a loop over a row meets touching pairs and
/// then apart ones, which a branch predictor follows; in slot order the touching test's outcome is
/// close to random (half of the pile's listed pairs touch). A 2D row (about three partners) is one
/// run in slot order (`mid[i]` is the row's end): there the two runs measured no gain. Whatever
/// needs the pairs in slot order merges the two runs ([`NeighborList::row_in_order`]).
#[derive(Clone, Debug)]
pub struct NeighborList<D: Dim> {
    /// Skin [d]: extra distance beyond contact kept in the list.
    pub skin: f64,
    /// Row starts, length `n + 1`.
    pub start: Vec<u32>,
    /// Where each row's second run (the partners not touching at the build; 3D only) starts,
    /// length `n`.
    pub mid: Vec<u32>,
    /// The rows of which a second-run pair has begun to touch since the build, ascending without
    /// repeats (kept by the force evaluation, which must then merge the row's two runs to sum its
    /// contacts in partner slot order; emptied by a build).
    pub late_rows: Vec<u32>,
    /// Partner slots, all greater than their row's slot.
    pub partner: Vec<u32>,
    /// Contact state per listed pair.
    pub state: Vec<PairState<D>>,
    /// Number of builds so far (since the last [`NeighborList::preload`]).
    pub builds: u64,
    /// Builds and preloads since the list was made, never reset: what a caller keeps to know
    /// whether the list (its pairs or their touching flags) was replaced since it last looked.
    generation: u64,
    x_at_build: Vec<D::Vector>,
    /// Each slot's squared displacement allowance [d^2] since the build: (skin / 2)^2, or more
    /// for a grain far from everything ([`NeighborList::widen_isolated`]).
    allow2: Vec<f64>,
    id_at_build: Vec<u32>,
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    /// The positions [d], radii [d] and fixed flags of `cell_items`' grains, in its order: a
    /// build reads each cell run's candidates from contiguous memory.
    cell_x: Vec<D::Vector>,
    cell_r: Vec<f64>,
    cell_fixed: Vec<bool>,
    carry: CarryMap<D::Tangent>,
    fill: Vec<u32>,
    row: Vec<u32>,
    /// A row's partners not touching at the build, while the touching ones are listed.
    apart: Vec<u32>,
    /// The previous list's rows, partners and states while a build with unchanged slots reads
    /// them (empty otherwise: spare buffers).
    old_start: Vec<u32>,
    old_partner: Vec<u32>,
    old_state: Vec<PairState<D>>,
    /// One old row's touching pairs (partner slot, Psi), ascending by slot.
    old_row: Vec<(u32, D::Tangent)>,
}

impl<D: Dim> NeighborList<D> {
    /// An empty list with the given skin [d] (must be > 0).
    pub fn new(skin: f64) -> Self {
        NeighborList {
            skin,
            start: vec![0],
            mid: Vec::new(),
            late_rows: Vec::new(),
            partner: Vec::new(),
            state: Vec::new(),
            builds: 0,
            generation: 0,
            x_at_build: Vec::new(),
            allow2: Vec::new(),
            id_at_build: Vec::new(),
            cell_of: Vec::new(),
            cell_start: Vec::new(),
            cell_items: Vec::new(),
            cell_x: Vec::new(),
            cell_r: Vec::new(),
            cell_fixed: Vec::new(),
            carry: CarryMap::default(),
            fill: Vec::new(),
            row: Vec::new(),
            apart: Vec::new(),
            old_start: Vec::new(),
            old_partner: Vec::new(),
            old_state: Vec::new(),
            old_row: Vec::new(),
        }
    }

    /// True when the list may have become incomplete: the grain count changed since the build, or
    /// a grain moved more than its allowance ([`NeighborList::allow2`]).
    pub fn needs_rebuild(&self, grains: &Grains<D>) -> bool {
        if grains.len() != self.x_at_build.len() || self.builds == 0 {
            return true;
        }
        grains
            .x
            .iter()
            .zip(&self.x_at_build)
            .zip(&self.allow2)
            .any(|((&x, &x0), &a2)| (x - x0).norm2() > a2)
    }

    /// Builds and preloads since the list was made (never reset, unlike `builds`).
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Positions at the last build (empty before the first, or after [`NeighborList::preload`]).
    pub fn x_at_build(&self) -> &[D::Vector] {
        &self.x_at_build
    }

    /// Each slot's squared displacement [d^2] since the build beyond which the list may be
    /// incomplete: (skin / 2)^2, or more for the grains [`NeighborList::widen_isolated`] widened.
    /// A pair not listed has a surface gap of at least the skin at the build; while each grain
    /// stays within its allowance, the two allowances add up to no more than that gap, so the
    /// pair cannot touch. Empty before the first build.
    pub fn allow2(&self) -> &[f64] {
        &self.allow2
    }

    /// Sets every allowance back to half the skin, valid whatever the walls are: for a world
    /// whose walls changed after the build (the widened allowances took the walls of the build).
    pub fn narrow_allowances(&mut self) {
        let half2 = self.half_skin2();
        self.allow2.iter_mut().for_each(|a2| *a2 = half2);
    }

    /// The allowance every grain has: (skin / 2)^2 [d^2].
    fn half_skin2(&self) -> f64 {
        0.25 * self.skin * self.skin
    }

    /// Widens the allowance of mobile grains that have no listed pair (a grain falling onto the
    /// pile: in the bench's 3D pile every rebuild was one, moving its half skin in ~130 steps) to
    /// 0.45 of their surface gap to the nearest other grain, and at most their gap to every wall
    /// plane less a skin (`wall_gap(x, r)`: the smallest `|distance| - r` over the walls, whose
    /// own test then keeps its second skin of margin). Never below skin / 2.
    ///
    /// Why the list stays complete: a pair (i, j) not listed has a gap `g_ij >= skin`, and each
    /// grain's gap to its nearest `g_k <= g_ij`; with `a_k = max(skin/2, 0.45 g_k)`, `a_i + a_j
    /// <= max(skin, 0.9 g_ij) <= g_ij`, so while each moves less than its allowance the pair stays
    /// apart (0.45, not 0.5, leaves a tenth of the gap for rounding). At most [`MAX_WIDENED`]
    /// grains (the first in slot order), each an O(N) scan. Call after a build.
    pub fn widen_isolated(&mut self, grains: &Grains<D>, wall_gap: impl Fn(D::Vector, f64) -> f64) {
        let n = grains.len();
        if self.allow2.len() != n || n == 0 {
            return;
        }
        self.fill.clear();
        self.fill.resize(n, 0);
        for i in 0..n {
            let row = self.start[i + 1] - self.start[i];
            self.fill[i] += row;
        }
        for &j in &self.partner {
            self.fill[j as usize] += 1;
        }
        let half = 0.5 * self.skin;
        let mut widened = 0;
        for i in 0..n {
            if widened == MAX_WIDENED {
                break;
            }
            if self.fill[i] != 0 || grains.is_fixed(i) {
                continue;
            }
            let (xi, ri) = (grains.x[i], grains.r[i]);
            if !xi.norm2().is_finite() {
                continue; // a blown-up grain keeps the half skin (the guard stops the run)
            }
            widened += 1;
            let mut gap = f64::INFINITY;
            for j in (0..n).filter(|&j| j != i) {
                gap = gap.min((grains.x[j] - xi).norm() - ri - grains.r[j]);
            }
            let allowance = (0.45 * gap).min(wall_gap(xi, ri) - self.skin);
            if allowance > half {
                self.allow2[i] = allowance * allowance;
            }
        }
    }

    /// The list indices of row `i`'s pairs in ascending partner slot order (the two runs merged).
    pub fn row_in_order(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        let (start, mid, end) = (
            self.start[i] as usize,
            self.mid[i] as usize,
            self.start[i + 1] as usize,
        );
        merged_runs(start..mid, mid..end, |a, b| {
            self.partner[a] < self.partner[b]
        })
    }

    /// Number of listed pairs.
    pub fn len(&self) -> usize {
        self.partner.len()
    }

    /// True when no pair is listed.
    pub fn is_empty(&self) -> bool {
        self.partner.is_empty()
    }

    /// The pairs that touch now, keyed by (smaller id, larger id), with their tangential
    /// displacement (for state files).
    pub fn touching(&self) -> Vec<((u32, u32), D::Tangent)> {
        let mut out = Vec::new();
        if self.builds == 0 {
            // Preloaded histories not yet applied by a build (a state just loaded).
            out.extend(self.carry.iter().map(|(&k, &p)| (k, p)));
            out.sort_by_key(|e| e.0);
            return out;
        }
        for i in 0..self.start.len() - 1 {
            for k in self.start[i] as usize..self.start[i + 1] as usize {
                if self.state[k].touching {
                    let (a, b) = (
                        self.id_at_build[i],
                        self.id_at_build[self.partner[k] as usize],
                    );
                    out.push((key(a, b), self.state[k].psi));
                }
            }
        }
        out.sort_by_key(|e| e.0);
        out
    }

    /// Seeds the list with contact histories (from a state file): applied at the next build.
    pub fn preload(&mut self, contacts: &[((u32, u32), D::Tangent)]) {
        self.carry.clear();
        self.carry.extend(contacts.iter().copied());
        self.builds = 0;
        self.generation += 1;
        self.x_at_build.clear();
        self.allow2.clear();
    }

    /// Rebuilds the list for the current grains, carrying touching pairs' state over by id.
    ///
    /// When every slot holds the grain it held at the last build (nearly every build: only a
    /// feed, a removal or a sort changes the slots), a pair's id key is its slot pair, so each row
    /// takes its histories from the old list's same row by a merge of the two sorted partner
    /// lists, with no map. Otherwise the touching pairs go through a map keyed by id. Both give
    /// the same list.
    pub fn build(&mut self, grains: &Grains<D>) {
        let same_slots = self.builds > 0 && self.id_at_build == grains.id;
        if same_slots {
            // (`carry` is empty: a build leaves it so, and only a preload, which makes the next
            // build one by id, fills it.)
            std::mem::swap(&mut self.start, &mut self.old_start);
            std::mem::swap(&mut self.partner, &mut self.old_partner);
            std::mem::swap(&mut self.state, &mut self.old_state);
        } else if self.builds > 0 {
            // Remember the touching pairs of the old list, by id.
            self.carry.clear();
            for i in 0..self.start.len() - 1 {
                for k in self.start[i] as usize..self.start[i + 1] as usize {
                    if self.state[k].touching {
                        let j = self.partner[k] as usize;
                        self.carry.insert(
                            key(self.id_at_build[i], self.id_at_build[j]),
                            self.state[k].psi,
                        );
                    }
                }
            }
        }
        let n = grains.len();
        self.start.clear();
        self.mid.clear();
        self.late_rows.clear();
        self.partner.clear();
        self.state.clear();
        self.start.push(0);
        if n == 0 {
            self.finish(grains);
            return;
        }

        // Cell grid over the bounding box.
        let r_max = grains.r.iter().cloned().fold(0.0, f64::max);
        let side = 2.0 * r_max + self.skin;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for &x in &grains.x {
            for k in 0..D::D {
                lo[k] = lo[k].min(D::get(x, k));
                hi[k] = hi[k].max(D::get(x, k));
            }
        }
        let mut dims = [1usize; 3];
        for k in 0..D::D {
            dims[k] = (((hi[k] - lo[k]) / side).floor() as usize + 1).max(1);
        }
        let n_cells: usize = dims.iter().product();
        let cell_coord = |x: D::Vector| -> [usize; 3] {
            let mut c = [0usize; 3];
            for k in 0..D::D {
                c[k] = (((D::get(x, k) - lo[k]) / side) as usize).min(dims[k] - 1);
            }
            c
        };
        let flat = |c: [usize; 3]| c[0] + dims[0] * (c[1] + dims[1] * c[2]);

        // Counting sort of grains into cells.
        self.cell_of.clear();
        self.cell_start.clear();
        self.cell_start.resize(n_cells + 1, 0);
        for &x in &grains.x {
            let c = flat(cell_coord(x)) as u32;
            self.cell_of.push(c);
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..n_cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_items.clear();
        self.cell_items.resize(n, 0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.cell_start);
        for i in 0..n {
            let c = self.cell_of[i] as usize;
            self.cell_items[self.fill[c] as usize] = i as u32;
            self.fill[c] += 1;
        }

        self.cell_x.clear();
        self.cell_r.clear();
        self.cell_fixed.clear();
        for &j in &self.cell_items {
            let j = j as usize;
            self.cell_x.push(grains.x[j]);
            self.cell_r.push(grains.r[j]);
            self.cell_fixed.push(grains.is_fixed(j));
        }

        // Pairs: for each grain, the 3^D surrounding cells, partners of larger slot. The cells
        // cx - 1..=cx + 1 of a (cy, cz) are consecutive in the flat order, so their grains are one
        // run of `cell_items`: 3^(D-1) runs, each tested without a branch per candidate (whether
        // it is a later slot, not fixed with a fixed grain, and within reach), kept by a store
        // that always happens and a length that grows by the test's outcome.
        let mut row = std::mem::take(&mut self.row);
        row.clear();
        row.resize(n, 0);
        let span = |c: usize, k: usize| -> (usize, usize) {
            if k >= D::D {
                (0, 0)
            } else {
                (c.saturating_sub(1), (c + 1).min(dims[k] - 1))
            }
        };
        let (cell_items, cell_x, cell_r, cell_fixed) = (
            &self.cell_items[..n],
            &self.cell_x[..n],
            &self.cell_r[..n],
            &self.cell_fixed[..n],
        );
        for i in 0..n {
            let xi = grains.x[i];
            let ri = grains.r[i];
            let ci = cell_coord(xi);
            let fixed_i = grains.is_fixed(i);
            let (x0, x1) = span(ci[0], 0);
            let (y0, y1) = span(ci[1], 1);
            let (z0, z1) = span(ci[2], 2);
            let mut len = 0;
            for cz in z0..=z1 {
                for cy in y0..=y1 {
                    let run = self.cell_start[flat([x0, cy, cz])] as usize
                        ..self.cell_start[flat([x1, cy, cz]) + 1] as usize;
                    for t in run {
                        let j = cell_items[t];
                        let reach = ri + cell_r[t] + self.skin;
                        let near = (cell_x[t] - xi).norm2() < reach * reach;
                        let keep = (j as usize > i) & !(fixed_i & cell_fixed[t]) & near;
                        // A row holds at most n - 1 partners, so `len` < n here.
                        row[len] = j;
                        len += keep as usize;
                    }
                }
            }
            let row = &mut row[..len];
            row.sort_unstable();
            if same_slots {
                self.old_row.clear();
                let old = self.old_start[i] as usize..self.old_start[i + 1] as usize;
                for (&j, state) in self.old_partner[old.clone()]
                    .iter()
                    .zip(&self.old_state[old])
                {
                    if state.touching {
                        self.old_row.push((j, state.psi));
                    }
                }
                // The row's two runs, each ascending (a few pairs).
                self.old_row.sort_unstable_by_key(|e| e.0);
            }
            // In 3D the touching partners first, then the others (see the type's doc), each run
            // in slot order; in 2D one run.
            self.apart.clear();
            let mut next_old = 0;
            for &j in row.iter() {
                let carried = if same_slots {
                    // Old touching partners no longer listed are passed over (as the map drops
                    // them).
                    while self.old_row.get(next_old).is_some_and(|e| e.0 < j) {
                        next_old += 1;
                    }
                    match self.old_row.get(next_old) {
                        Some(&(o, psi)) if o == j => Some(psi),
                        _ => None,
                    }
                } else {
                    self.carry
                        .get(&key(grains.id[i], grains.id[j as usize]))
                        .copied()
                };
                match carried {
                    None if D::D == 3 => self.apart.push(j),
                    psi => {
                        self.partner.push(j);
                        self.state.push(match psi {
                            Some(psi) => PairState {
                                psi,
                                touching: true,
                            },
                            None => PairState::default(),
                        });
                    }
                }
            }
            self.mid.push(self.partner.len() as u32);
            self.partner.extend_from_slice(&self.apart);
            self.state.resize(self.partner.len(), PairState::default());
            self.start.push(self.partner.len() as u32);
        }
        self.row = row;
        self.old_start.clear();
        self.old_partner.clear();
        self.old_state.clear();
        self.finish(grains);
    }

    fn finish(&mut self, grains: &Grains<D>) {
        self.x_at_build.clear();
        self.x_at_build.extend_from_slice(&grains.x);
        self.allow2.clear();
        self.allow2.resize(grains.len(), self.half_skin2());
        self.id_at_build.clear();
        self.id_at_build.extend_from_slice(&grains.id);
        self.carry.clear();
        self.builds += 1;
        self.generation += 1;
    }
}

/// The indices of two runs `first` and `second`, each sorted by `before`, merged: the next index
/// is the first run's if `before(first's, second's)` or the second run is spent, else the second
/// run's. It walks a row's two runs in partner slot order, by the list's indices (as
/// [`NeighborList::row_in_order`]) or by the indices of anything kept in list order (the force
/// evaluation's contacts).
pub fn merged_runs(
    first: std::ops::Range<usize>,
    second: std::ops::Range<usize>,
    before: impl Fn(usize, usize) -> bool,
) -> impl Iterator<Item = usize> {
    let (mut a, mut b) = (first, second);
    std::iter::from_fn(move || {
        let take_a = !a.is_empty() && (b.is_empty() || before(a.start, b.start));
        if take_a {
            a.next()
        } else {
            b.next()
        }
    })
}

#[inline(always)]
fn key(a: u32, b: u32) -> (u32, u32) {
    if a < b {
        (a, b)
    } else {
        (b, a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::dim::{Vec2, Vec3, D2, D3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn brute<D: Dim>(g: &Grains<D>, skin: f64) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for i in 0..g.len() {
            for j in i + 1..g.len() {
                if g.is_fixed(i) && g.is_fixed(j) {
                    continue;
                }
                let reach = g.r[i] + g.r[j] + skin;
                if (g.x[j] - g.x[i]).norm2() < reach * reach {
                    out.push((i, j));
                }
            }
        }
        out
    }

    fn listed<D: Dim>(nl: &NeighborList<D>) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for i in 0..nl.start.len() - 1 {
            for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                out.push((i, nl.partner[k] as usize));
            }
        }
        out.sort();
        out
    }

    /// 400 grains of diameter 0.8..1 placed at random in 2D and in 3D, every tenth fixed.
    fn random_grains(rng: &mut ChaCha8Rng) -> (Grains<D2>, Grains<D3>) {
        let mut g2: Grains<D2> = Grains::default();
        let mut g3: Grains<D3> = Grains::default();
        for k in 0..400 {
            let d = rng.random_range(0.8..1.0);
            let fixed = k % 10 == 0;
            g2.push(
                Vec2::new(rng.random_range(-10.0..10.0), rng.random_range(0.0..6.0)),
                Vec2::zero(),
                d,
                fixed,
            );
            g3.push(
                Vec3::new(
                    rng.random_range(-4.0..4.0),
                    rng.random_range(-4.0..4.0),
                    rng.random_range(0.0..4.0),
                ),
                Vec3::zero(),
                d,
                fixed,
            );
        }
        (g2, g3)
    }

    /// The cell-list build finds exactly the pairs an O(N^2) scan finds (2D and 3D, with fixed
    /// grains, whose mutual pairs are left out).
    #[test]
    fn cell_build_equals_brute_force() {
        let (g2, g3) = random_grains(&mut ChaCha8Rng::seed_from_u64(7));
        let mut n2 = NeighborList::<D2>::new(0.3);
        n2.build(&g2);
        assert_eq!(listed(&n2), brute(&g2, 0.3));
        let mut n3 = NeighborList::<D3>::new(0.3);
        n3.build(&g3);
        assert_eq!(listed(&n3), brute(&g3, 0.3));
    }

    /// A list of `g` whose pairs were marked touching at random (half of them) and then rebuilt
    /// (carrying the marks).
    fn rebuilt_with_random_touching<D: Dim>(
        g: &Grains<D>,
        rng: &mut ChaCha8Rng,
    ) -> NeighborList<D> {
        let mut nl = NeighborList::<D>::new(0.3);
        nl.build(g);
        for k in 0..nl.len() {
            nl.state[k].touching = rng.random_bool(0.5);
        }
        let touching_before = nl.touching();
        nl.build(g);
        assert_eq!(nl.touching(), touching_before);
        nl
    }

    /// A rebuild with every slot unchanged takes the histories from the old list's rows; it must
    /// give the list the id map gives (a fresh list preloaded with the old one's touching pairs):
    /// the same rows, runs, partners, Psi and flags, also when grains moved so far that some
    /// touching pairs leave the list (2D and 3D, with fixed grains).
    #[test]
    fn rebuild_in_place_equals_rebuild_by_id() {
        fn check<D: Dim>(mut g: Grains<D>, rng: &mut ChaCha8Rng, psi: impl Fn(f64) -> D::Tangent) {
            let mut nl = NeighborList::<D>::new(0.3);
            nl.build(&g);
            for k in 0..nl.len() {
                nl.state[k] = PairState {
                    psi: psi(rng.random_range(-0.1..0.1)),
                    touching: rng.random_bool(0.5),
                };
            }
            for i in 0..g.len() {
                if !g.is_fixed(i) {
                    let c: Vec<f64> = (0..D::D).map(|_| rng.random_range(-0.4..0.4)).collect();
                    g.x[i] += D::from_slice(&c);
                }
            }
            let mut by_id = NeighborList::<D>::new(0.3);
            by_id.preload(&nl.touching());
            by_id.build(&g);
            let pairs_before = listed(&nl);
            nl.build(&g);
            assert_ne!(listed(&nl), pairs_before, "no pair left or joined the list");
            assert!(nl.state.iter().filter(|s| s.touching).count() > 100);
            let states = |l: &NeighborList<D>| -> Vec<(D::Tangent, bool)> {
                l.state.iter().map(|s| (s.psi, s.touching)).collect()
            };
            assert_eq!(
                (&nl.start, &nl.mid, &nl.partner, states(&nl)),
                (&by_id.start, &by_id.mid, &by_id.partner, states(&by_id))
            );
        }
        let mut rng = ChaCha8Rng::seed_from_u64(19);
        let (g2, g3) = random_grains(&mut rng);
        check(g2, &mut rng, |a| a);
        check(g3, &mut rng, |a| Vec3::new(a, -0.5 * a, 2.0 * a));
    }

    /// The widened allowances keep the list complete: for every pair not listed the two grains'
    /// allowances add up to no more than the pair's surface gap, and no grain that the walls'
    /// test leaves out (`|distance| >= r + 2 skin`) can come within a skin of the plane (3D, a
    /// dense bed on a floor, with a few grains scattered above it, one far from them 2 d over the
    /// floor, and two isolated grains 3 d apart, which a factor over 0.5 of the gap would let
    /// meet).
    #[test]
    fn widened_allowances_keep_the_list_complete() {
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        let mut g: Grains<D3> = Grains::default();
        for _ in 0..300 {
            let x = Vec3::new(
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(0.5..2.5),
            );
            g.push(x, Vec3::zero(), rng.random_range(0.8..1.0), false);
        }
        // Far from every grain, 2 d above the floor: its allowance is the floor's.
        g.push(Vec3::new(15.0, 15.0, 2.5), Vec3::zero(), 1.0, false);
        for _ in 0..MAX_WIDENED - 3 {
            let x = Vec3::new(
                rng.random_range(-6.0..6.0),
                rng.random_range(-6.0..6.0),
                rng.random_range(4.0..30.0),
            );
            g.push(x, Vec3::zero(), 1.0, false);
        }
        g.push(Vec3::new(20.0, 0.0, 10.0), Vec3::zero(), 1.0, false);
        g.push(Vec3::new(24.0, 0.0, 10.0), Vec3::zero(), 1.0, false);
        let mut nl = NeighborList::<D3>::new(0.3);
        nl.build(&g);
        let floor_gap = |x: Vec3, r: f64| x.z.abs() - r;
        nl.widen_isolated(&g, floor_gap);
        let a: Vec<f64> = nl.allow2().iter().map(|a2| a2.sqrt()).collect();
        let half = 0.5 * nl.skin;
        let widened = a.iter().filter(|&&a| a > half).count();
        assert!(widened >= 4, "{a:?}");
        let n = g.len();
        assert!(a[n - 1] > 1.0 && a[n - 2] > 1.0, "the isolated pair: {a:?}");
        assert!(
            (a[300] - (2.0 - nl.skin)).abs() < 1e-12,
            "the grain over the floor: {a:?}"
        );
        let listed: std::collections::HashSet<(usize, usize)> = listed(&nl).into_iter().collect();
        for i in 0..n {
            for j in i + 1..n {
                if !listed.contains(&(i, j)) {
                    let gap = (g.x[j] - g.x[i]).norm() - g.r[i] - g.r[j];
                    assert!(
                        a[i] + a[j] <= gap,
                        "pair {i} {j}: {} + {} > {gap}",
                        a[i],
                        a[j]
                    );
                }
            }
            if floor_gap(g.x[i], g.r[i]) >= 2.0 * nl.skin {
                assert!(floor_gap(g.x[i], g.r[i]) - a[i] >= nl.skin, "grain {i}");
            }
        }
        nl.narrow_allowances();
        assert!(nl.allow2().iter().all(|&a2| a2 == 0.25 * nl.skin * nl.skin));
    }

    /// A 3D row is two runs, each ascending by partner slot: the pairs carried as touching, then
    /// the others; `row_in_order` gives the row in slot order. A 2D row is one run.
    #[test]
    fn rows_list_touching_pairs_first() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut g: Grains<D3> = Grains::default();
        for _ in 0..300 {
            g.push(
                Vec3::new(
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-3.0..3.0),
                    rng.random_range(0.0..3.0),
                ),
                Vec3::zero(),
                rng.random_range(0.8..1.0),
                false,
            );
        }
        let nl = rebuilt_with_random_touching(&g, &mut rng);
        let mut both_runs = 0;
        for i in 0..g.len() {
            let (start, mid, end) = (
                nl.start[i] as usize,
                nl.mid[i] as usize,
                nl.start[i + 1] as usize,
            );
            assert!(start <= mid && mid <= end);
            assert!((start..mid).all(|k| nl.state[k].touching));
            assert!((mid..end).all(|k| !nl.state[k].touching));
            for run in [start..mid, mid..end] {
                let slots = &nl.partner[run];
                assert!(slots.windows(2).all(|w| w[0] < w[1]), "row {i}: {slots:?}");
            }
            both_runs += (start < mid && mid < end) as usize;
            let ordered: Vec<u32> = nl.row_in_order(i).map(|k| nl.partner[k]).collect();
            let mut expected = nl.partner[start..end].to_vec();
            expected.sort_unstable();
            assert_eq!(ordered, expected, "row {i}");
        }
        assert!(both_runs > 50, "only {both_runs} rows with both runs");
        assert!(nl.late_rows.is_empty());

        let mut g2: Grains<D2> = Grains::default();
        for _ in 0..300 {
            g2.push(
                Vec2::new(rng.random_range(-8.0..8.0), rng.random_range(0.0..8.0)),
                Vec2::zero(),
                rng.random_range(0.8..1.0),
                false,
            );
        }
        let nl2 = rebuilt_with_random_touching(&g2, &mut rng);
        for i in 0..g2.len() {
            assert_eq!(nl2.mid[i], nl2.start[i + 1], "2D row {i} is not one run");
            let slots = &nl2.partner[nl2.start[i] as usize..nl2.start[i + 1] as usize];
            assert!(slots.windows(2).all(|w| w[0] < w[1]), "row {i}: {slots:?}");
        }
    }

    /// Touching pairs keep their tangential displacement when the list is rebuilt after grains are
    /// removed (slots shift) — history follows ids, not slots.
    #[test]
    fn history_survives_rebuild_and_removal() {
        let mut g: Grains<D2> = Grains::default();
        for k in 0..5 {
            g.push(Vec2::new(0.95 * k as f64, 0.0), Vec2::zero(), 1.0, false);
        }
        let mut nl = NeighborList::<D2>::new(0.2);
        nl.build(&g);
        for k in 0..nl.len() {
            nl.state[k] = PairState {
                psi: 0.1 * (k + 1) as f64,
                touching: true,
            };
        }
        let before: HashMap<_, _> = nl.touching().into_iter().collect();
        let keep = [false, true, true, true, true];
        g.retain(&keep);
        nl.build(&g);
        let after: HashMap<_, _> = nl.touching().into_iter().collect();
        assert_eq!(after.len(), before.len() - 1);
        for (k, psi) in after {
            assert_eq!(before[&k], psi);
        }
    }
}
