//! The grains of a scene, stored as a structure of arrays.
//!
//! Every grain is a sphere of diameter d_i (mobile grains: uniform in (0.8, 1) d), mass
//! m_i = d_i^3 [m] and moment of inertia I_i = 2 m_i r_i^2 / 5 (`docs/model.md`, Grains). Fixed grains
//! (the 2D table, the 3D rim) live in the same arrays with zero inverse mass and inertia, so the
//! contact loop treats every pair alike. Each grain carries a stable `id`, which identifies it in
//! contact histories across neighbour-list rebuilds, removals and reordering.

use super::dim::{Dim, Linear};
use serde::{Deserialize, Serialize};

/// Per-grain state and work arrays. Index `i` is the grain's current slot; `id[i]` never changes.
#[derive(Clone, Debug, Default)]
pub struct Grains<D: Dim> {
    /// Centre positions [d].
    pub x: Vec<D::Vector>,
    /// Velocities [sqrt(g d)].
    pub v: Vec<D::Vector>,
    /// Angular velocities [sqrt(g/d)].
    pub w: Vec<D::AngVector>,
    /// Radii r_i = d_i / 2 [d].
    pub r: Vec<f64>,
    /// Masses m_i = d_i^3 [m] (also for fixed grains, for bookkeeping).
    pub m: Vec<f64>,
    /// Inverse masses [1/m]; 0 for fixed grains.
    pub inv_m: Vec<f64>,
    /// Inverse moments of inertia 1 / (2 m_i r_i^2 / 5) [1/(m d^2)]; 0 for fixed grains.
    pub inv_i: Vec<f64>,
    /// Stable identifiers.
    pub id: Vec<u32>,
    /// Force on each grain from the last evaluation, gravity included [m g].
    pub f: Vec<D::Vector>,
    /// Torque on each grain from the last evaluation [m g d].
    pub tau: Vec<D::AngVector>,
    /// Number of contacts (grains and walls) each grain had in the last evaluation.
    pub n_contacts: Vec<u32>,
    next_id: u32,
}

/// `v[k] = old v[order[k]]` for every k (`order` a permutation of `v`'s indices).
pub fn permute_vec<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
    *v = order.iter().map(|&k| v[k]).collect();
}

/// One operation done alike to every per-slot array of [`Grains`] and of
/// [`crate::dem::sleep::SleepState`] (their `for_each_slot_array` lists the arrays once, for
/// `permute`, `retain` and resets).
pub trait SlotArrayOp {
    /// Applies the operation to one array (one element per slot).
    fn apply<T: Copy + Default>(&mut self, v: &mut Vec<T>);
}

/// Reorders: slot k takes the element of slot `order[k]` ([`permute_vec`]).
pub struct Permute<'a>(pub &'a [usize]);

impl SlotArrayOp for Permute<'_> {
    fn apply<T: Copy + Default>(&mut self, v: &mut Vec<T>) {
        permute_vec(v, self.0);
    }
}

/// Keeps the elements of the slots `i` with `keep[i]` true, in their order.
pub struct Retain<'a>(pub &'a [bool]);

impl SlotArrayOp for Retain<'_> {
    fn apply<T: Copy + Default>(&mut self, v: &mut Vec<T>) {
        assert_eq!(v.len(), self.0.len(), "one keep flag per slot");
        let mut keep = self.0.iter();
        v.retain(|_| keep.next().copied().unwrap_or(false));
    }
}

/// Appends one element, the type's default, to every array.
pub struct PushDefault;

impl SlotArrayOp for PushDefault {
    fn apply<T: Copy + Default>(&mut self, v: &mut Vec<T>) {
        v.push(T::default());
    }
}

/// Empties every array.
pub struct Clear;

impl SlotArrayOp for Clear {
    fn apply<T: Copy + Default>(&mut self, v: &mut Vec<T>) {
        v.clear();
    }
}

/// One grain as saved in a state file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct GrainRecord<D: Dim> {
    /// Stable id.
    pub id: u32,
    /// Diameter [d].
    pub diameter: f64,
    /// Whether the grain is fixed (part of the table or rim).
    pub fixed: bool,
    /// Position [d].
    pub x: D::Vector,
    /// Velocity [sqrt(g d)].
    pub v: D::Vector,
    /// Angular velocity [sqrt(g/d)].
    pub w: D::AngVector,
}

impl<D: Dim> Grains<D> {
    /// Number of grains, fixed ones included.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when there are no grains.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Whether grain `i` is fixed.
    #[inline(always)]
    pub fn is_fixed(&self, i: usize) -> bool {
        self.inv_m[i] == 0.0
    }

    /// Adds a grain of `diameter` [d] at `x` with velocity `v`; returns its slot.
    pub fn push(&mut self, x: D::Vector, v: D::Vector, diameter: f64, fixed: bool) -> usize {
        let id = self.next_id;
        self.next_id += 1;
        self.push_with_id(id, x, v, D::AngVector::zero(), diameter, fixed)
    }

    fn push_with_id(
        &mut self,
        id: u32,
        x: D::Vector,
        v: D::Vector,
        w: D::AngVector,
        diameter: f64,
        fixed: bool,
    ) -> usize {
        let radius = 0.5 * diameter;
        let mass = diameter * diameter * diameter;
        // The pattern names every field (as in `for_each_slot_array`), so a field added later
        // does not compile until it is given its value here.
        let Grains {
            x: xs,
            v: vs,
            w: ws,
            r,
            m,
            inv_m,
            inv_i,
            id: ids,
            f,
            tau,
            n_contacts,
            next_id,
        } = self;
        xs.push(x);
        vs.push(v);
        ws.push(w);
        r.push(radius);
        m.push(mass);
        inv_m.push(if fixed { 0.0 } else { 1.0 / mass });
        inv_i.push(if fixed {
            0.0
        } else {
            1.0 / (0.4 * mass * radius * radius)
        });
        ids.push(id);
        f.push(D::Vector::zero());
        tau.push(D::AngVector::zero());
        n_contacts.push(0);
        *next_id = (*next_id).max(id + 1);
        xs.len() - 1
    }

    /// Applies `op` to every per-slot array. The pattern names every field, so a field added
    /// later does not compile until it is placed here, and so in [`Grains::permute`] and
    /// [`Grains::retain`] ([`Grains::push`] names every field in its own pattern).
    fn for_each_slot_array(&mut self, op: &mut impl SlotArrayOp) {
        let Grains {
            x,
            v,
            w,
            r,
            m,
            inv_m,
            inv_i,
            id,
            f,
            tau,
            n_contacts,
            next_id: _,
        } = self;
        op.apply(x);
        op.apply(v);
        op.apply(w);
        op.apply(r);
        op.apply(m);
        op.apply(inv_m);
        op.apply(inv_i);
        op.apply(id);
        op.apply(f);
        op.apply(tau);
        op.apply(n_contacts);
    }

    /// Reorders the slots: the grain in slot `order[k]` moves to slot k (`order` is a permutation
    /// of `0..len`). Ids, and so contact histories keyed by id, go with their grains.
    pub fn permute(&mut self, order: &[usize]) {
        debug_assert_eq!(order.len(), self.len());
        self.for_each_slot_array(&mut Permute(order));
    }

    /// Keeps the grains for which `keep[i]` is true, in their order. Returns the map from old slot
    /// to new slot (`None` for removed grains).
    pub fn retain(&mut self, keep: &[bool]) -> Vec<Option<usize>> {
        let mut j = 0;
        let map = keep
            .iter()
            .map(|&k| {
                k.then(|| {
                    j += 1;
                    j - 1
                })
            })
            .collect();
        self.for_each_slot_array(&mut Retain(keep));
        map
    }

    /// Kinetic energy of grain `i`, translational plus rotational [m g d].
    #[inline(always)]
    pub fn kinetic_energy(&self, i: usize) -> f64 {
        if self.is_fixed(i) {
            return 0.0;
        }
        let m = self.m[i];
        let inertia = 0.4 * m * self.r[i] * self.r[i];
        0.5 * m * self.v[i].norm2() + 0.5 * inertia * self.w[i].norm2()
    }

    /// The slot of every grain, keyed by its stable id (for restoring saved histories).
    pub fn slots_by_id(&self) -> std::collections::HashMap<u32, usize> {
        self.id.iter().enumerate().map(|(i, &id)| (id, i)).collect()
    }

    /// The id the next added grain gets (for state files: removed grains' ids are not reused).
    pub fn next_id(&self) -> u32 {
        self.next_id
    }

    /// Sets the id the next added grain gets (never below one past the largest id present).
    pub fn set_next_id(&mut self, id: u32) {
        self.next_id = self.next_id.max(id);
    }

    /// The grains as records (for state files), in slot order.
    pub fn records(&self) -> Vec<GrainRecord<D>> {
        (0..self.len())
            .map(|i| GrainRecord {
                id: self.id[i],
                diameter: 2.0 * self.r[i],
                fixed: self.is_fixed(i),
                x: self.x[i],
                v: self.v[i],
                w: self.w[i],
            })
            .collect()
    }

    /// Rebuilds grains from records (inverse of [`Grains::records`]).
    pub fn from_records(records: &[GrainRecord<D>]) -> Self {
        let mut g = Grains::default();
        for rec in records {
            g.push_with_id(rec.id, rec.x, rec.v, rec.w, rec.diameter, rec.fixed);
        }
        g
    }
}
