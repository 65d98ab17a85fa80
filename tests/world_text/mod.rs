//! A world's grains as exact text, shared by the tests that compare two runs bit for bit.

use sandpile::dem::{Dim, World};
use std::collections::BTreeMap;

/// Every grain's state as exact text (`{:?}` of f64 reads back to the same bits), by id.
pub fn grains_by_id<D: Dim>(w: &World<D>) -> BTreeMap<u32, String> {
    let g = &w.grains;
    let s = &w.sleep;
    (0..g.len())
        .map(|i| {
            let text = format!(
                "{:?} {:?} {:?} {:?} {:?} {} {} {} {:?} {} {:?} {} {}",
                g.x[i],
                g.v[i],
                g.w[i],
                g.f[i],
                g.tau[i],
                g.n_contacts[i],
                g.r[i],
                g.inv_m[i],
                s.flag[i],
                s.asleep[i],
                s.still[i],
                s.frozen[i],
                s.buried[i]
            );
            (g.id[i], text)
        })
        .collect()
}
