//! Formation templates with priorities (Sect. 2.2 "Formations", Sect. 3.2 step 5, Fig. 6).
//!
//! A template f is a list of offsets Δp_i^f (m, world frame) of each follower's slot relative to
//! the reference point c^f (the virtual leader's position): p_i^f = c^f + Δp_i^f. Slot i belongs
//! to follower i (the paper's fixed slot indices). Templates carry a priority; a larger number is
//! preferred when the team chooses which formation to fly (used from the framework issue on).
//!
//! Also here: template generators for 1–16+ agents (square grid, line, column, wedge/V), the fit
//! test of step 5 (every slot, with the vehicle's ball, inside the common region), an optimal
//! slot assignment for a switch (Hungarian method; off by default in the paper-faithful mode,
//! where slot i is follower i's), and priority selection with hysteresis.

use serde::{Deserialize, Serialize};

use crate::dynamics::Vec3;
use crate::geometry::HPolytope;

/// Identifier of a formation template: its index in the scenario's list.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct FormationId(pub u32);

/// One formation template.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FormationTemplate {
    /// Name, e.g. "square".
    pub name: String,
    /// Priority: higher is preferred.
    pub priority: i32,
    /// Δp_i^f for follower i = 1..=N (index i − 1), m.
    pub offsets: Vec<Vec3>,
}

impl FormationTemplate {
    /// Δp_i^f of the follower with zero-based index `i`, m.
    pub fn offset(&self, i: usize) -> Vec3 {
        self.offsets[i]
    }

    /// The smallest distance between two slots, m (∞ for fewer than two slots).
    pub fn min_slot_spacing(&self) -> f64 {
        let mut d = f64::INFINITY;
        for i in 0..self.offsets.len() {
            for j in (i + 1)..self.offsets.len() {
                d = d.min((self.offsets[i] - self.offsets[j]).norm());
            }
        }
        d
    }

    /// The slots this template puts the team in around reference point `c` (m).
    pub fn slots(&self, c: &Vec3) -> Vec<Vec3> {
        self.offsets.iter().map(|o| c + o).collect()
    }

    /// The template with only the slots `kept` (slot indices; others and out-of-range ones
    /// dropped), for fitting a team with members down: its offsets are no longer indexed by
    /// follower, so it is for the footprint and the verdict only, never for a slot lookup.
    pub fn only_slots(&self, kept: impl IntoIterator<Item = usize>) -> Self {
        let offsets = kept.into_iter().filter_map(|k| self.offsets.get(k).copied()).collect();
        Self { name: self.name.clone(), priority: self.priority, offsets }
    }
}

impl FormationTemplate {
    fn centred(name: &str, priority: i32, mut offsets: Vec<Vec3>) -> Self {
        let c = offsets.iter().sum::<Vec3>() / offsets.len().max(1) as f64;
        offsets.iter_mut().for_each(|o| *o -= c);
        Self { name: name.into(), priority, offsets }
    }

    /// n slots on a near-square grid in the horizontal plane, `spacing` m apart, centred.
    pub fn grid(name: &str, priority: i32, n: usize, spacing: f64) -> Self {
        let cols = (n as f64).sqrt().ceil().max(1.0) as usize;
        let offsets = (0..n).map(|i| Vec3::new((i % cols) as f64, -((i / cols) as f64), 0.0) * spacing).collect();
        Self::centred(name, priority, offsets)
    }

    /// n slots side by side across the direction of travel (+x), along y, `spacing` m apart.
    pub fn line(name: &str, priority: i32, n: usize, spacing: f64) -> Self {
        Self::centred(name, priority, (0..n).map(|i| Vec3::new(0.0, -(i as f64) * spacing, 0.0)).collect())
    }

    /// n slots one behind the other along the direction of travel (+x), `spacing` m apart.
    pub fn column(name: &str, priority: i32, n: usize, spacing: f64) -> Self {
        Self::centred(name, priority, (0..n).map(|i| Vec3::new(-(i as f64) * spacing, 0.0, 0.0)).collect())
    }

    /// A wedge (V) opening backwards from a tip at the front: slot 0 at the tip, then
    /// alternately left and right, `spacing` m apart along each arm at half-angle `half_angle`
    /// (rad) from the direction of travel (+x).
    pub fn wedge(name: &str, priority: i32, n: usize, spacing: f64, half_angle: f64) -> Self {
        let (s, c) = half_angle.sin_cos();
        let offsets = (0..n)
            .map(|i| {
                let k = i.div_ceil(2) as f64;
                let side = if i % 2 == 1 { 1.0 } else { -1.0 };
                Vec3::new(-k * spacing * c, side * k * spacing * s, 0.0)
            })
            .collect();
        Self::centred(name, priority, offsets)
    }

    /// Whether the formation around `c` (m) fits: every slot with the vehicle's ball of
    /// `radius` (m) inside `region` (aₖᵀp + r‖aₖ‖ ≤ bₖ for every face) — step 5 of Sect. 3.2.
    pub fn fits(&self, c: &Vec3, region: &HPolytope<3>, radius: f64) -> bool {
        self.offsets.iter().all(|o| region.contains_ball(&(c + o), radius, 0.0))
    }
}

/// The slot for each agent that minimises the sum of squared distances from `positions` to
/// `slots` (equal lengths): `result[i]` is agent i's slot. Hungarian method, O(n³).
pub fn assign_slots(positions: &[Vec3], slots: &[Vec3]) -> Vec<usize> {
    let n = positions.len();
    assert_eq!(n, slots.len(), "one slot per agent");
    if n == 0 {
        return Vec::new();
    }
    // Jonker–Volgenant style shortest augmenting paths on the cost matrix (1-based internals).
    let cost = |i: usize, j: usize| (positions[i - 1] - slots[j - 1]).norm_squared();
    let (mut u, mut v) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    let mut p = vec![0usize; n + 1]; // p[j]: agent assigned to slot j
    let mut way = vec![0usize; n + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![f64::INFINITY; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let (mut delta, mut j1) = (f64::INFINITY, 0);
            for j in 1..=n {
                if !used[j] {
                    let cur = cost(i0, j) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![0usize; n];
    for j in 1..=n {
        out[p[j] - 1] = j - 1;
    }
    out
}

/// Priority selection with hysteresis: the team keeps its formation while it fits; a
/// higher-priority template must fit in `needed` consecutive checks before the team goes back
/// to it, so that it does not flip at the edge of a corridor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FormationSelector {
    /// Consecutive fits required before switching to a higher-priority template.
    pub needed: u32,
    /// While set, the team does not move up to a template of a higher priority than this one
    /// while its current template fits (the passage that made it move down is not yet behind
    /// it, agent/commit.rs); a current template that no longer fits is still replaced by the
    /// best that fits, at once.
    #[serde(default)]
    pub ceiling: Option<i32>,
    streak: u32,
    candidate: Option<FormationId>,
}

impl FormationSelector {
    /// A selector needing `needed` consecutive fits to move up in priority.
    pub fn new(needed: u32) -> Self {
        Self { needed, ceiling: None, streak: 0, candidate: None }
    }

    /// The formation to fly next, given the current one and which templates fit now. None:
    /// no template fits (goal seeking).
    pub fn choose(
        &mut self,
        templates: &[FormationTemplate],
        current: FormationId,
        fits: impl Fn(FormationId) -> bool,
    ) -> Option<FormationId> {
        // Highest priority first; ties by index.
        let mut order: Vec<FormationId> = (0..templates.len() as u32).map(FormationId).collect();
        order.sort_by(|a, b| templates[b.0 as usize].priority.cmp(&templates[a.0 as usize].priority).then(a.cmp(b)));
        let cur_ok = fits(current);
        let under = |f: FormationId| !cur_ok || self.ceiling.is_none_or(|cap| templates[f.0 as usize].priority <= cap);
        let best = order.iter().copied().find(|&f| fits(f) && under(f));
        let cur_pri = templates[current.0 as usize].priority;
        match best {
            None => {
                self.streak = 0;
                self.candidate = None;
                None
            }
            Some(b) if cur_ok && templates[b.0 as usize].priority > cur_pri => {
                // Moving up: only after `needed` consecutive fits of the same candidate.
                if self.candidate == Some(b) {
                    self.streak += 1;
                } else {
                    self.candidate = Some(b);
                    self.streak = 1;
                }
                if self.streak >= self.needed {
                    self.streak = 0;
                    self.candidate = None;
                    Some(b)
                } else {
                    Some(current)
                }
            }
            Some(_) if cur_ok => {
                self.streak = 0;
                self.candidate = None;
                Some(current)
            }
            // The current formation no longer fits: the best that fits, at once (safety).
            Some(b) => {
                self.streak = 0;
                self.candidate = None;
                Some(b)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A template with slots left out keeps the others' offsets (for the fit of a team with
    /// members down), its name and priority; slots outside the template are ignored.
    #[test]
    fn only_slots_keeps_the_slots_named() {
        let sq = FormationTemplate::grid("square", 2, 4, 1.0);
        let three = sq.only_slots([0, 2, 3, 9]);
        assert_eq!(three.offsets, vec![sq.offsets[0], sq.offsets[2], sq.offsets[3]]);
        assert_eq!((three.name.as_str(), three.priority), ("square", 2));
        assert!(sq.only_slots([]).offsets.is_empty());
    }

    /// The Hungarian assignment is optimal: equal to brute force over all permutations.
    #[test]
    fn slot_assignment_is_optimal() {
        let mut s = 0x5eed_u64 | 1;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for n in 1..=7usize {
            for _ in 0..20 {
                let pos: Vec<Vec3> = (0..n).map(|_| Vec3::new(rnd(), rnd(), rnd())).collect();
                let slots: Vec<Vec3> = (0..n).map(|_| Vec3::new(rnd(), rnd(), rnd())).collect();
                let a = assign_slots(&pos, &slots);
                let total = |perm: &[usize]| -> f64 {
                    perm.iter().enumerate().map(|(i, &j)| (pos[i] - slots[j]).norm_squared()).sum()
                };
                let mut perm: Vec<usize> = (0..n).collect();
                let mut best = f64::INFINITY;
                // Heap's algorithm.
                let mut c = vec![0usize; n];
                best = best.min(total(&perm));
                let mut i = 0;
                while i < n {
                    if c[i] < i {
                        if i % 2 == 0 {
                            perm.swap(0, i);
                        } else {
                            perm.swap(c[i], i);
                        }
                        best = best.min(total(&perm));
                        c[i] += 1;
                        i = 0;
                    } else {
                        c[i] = 0;
                        i += 1;
                    }
                }
                let mut sorted = a.clone();
                sorted.sort_unstable();
                assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "a permutation");
                assert!((total(&a) - best).abs() < 1e-12, "n {n}: {} vs {best}", total(&a));
            }
        }
    }

    #[test]
    fn generators_give_spaced_centred_templates() {
        for n in 1..=16 {
            for t in [
                FormationTemplate::grid("grid", 3, n, 0.5),
                FormationTemplate::line("line", 1, n, 0.4),
                FormationTemplate::column("column", 0, n, 0.4),
                FormationTemplate::wedge("wedge", 2, n, 0.5, 0.6),
            ] {
                assert_eq!(t.offsets.len(), n);
                assert!(t.offsets.iter().sum::<Vec3>().norm() < 1e-12, "{} not centred", t.name);
                if n > 1 {
                    assert!(t.min_slot_spacing() >= 0.4 - 1e-12, "{} n {n}: {}", t.name, t.min_slot_spacing());
                }
            }
        }
    }

    /// The corridor case of the paper: the square does not fit between two walls, the line
    /// does; hysteresis keeps the line for `needed` checks after the square fits again.
    #[test]
    fn fit_and_selection_with_hysteresis() {
        let square = FormationTemplate::grid("square", 2, 4, 0.8);
        let line = FormationTemplate::column("line", 1, 4, 0.4);
        let templates = vec![square.clone(), line.clone()];
        // A corridor 0.6 m wide along x.
        let corridor = HPolytope::from_box(&Vec3::new(-5.0, -0.3, 0.0), &Vec3::new(5.0, 0.3, 2.0));
        let open = HPolytope::from_box(&Vec3::new(-5.0, -3.0, 0.0), &Vec3::new(5.0, 3.0, 2.0));
        let c = Vec3::new(0.0, 0.0, 1.0);
        assert!(!square.fits(&c, &corridor, 0.1) && line.fits(&c, &corridor, 0.1));
        assert!(square.fits(&c, &open, 0.1));
        let mut sel = FormationSelector::new(3);
        let fits_in = |r: &HPolytope<3>| {
            let r = r.clone();
            let t = templates.clone();
            move |f: FormationId| t[f.0 as usize].fits(&c, &r, 0.1)
        };
        assert_eq!(sel.choose(&templates, FormationId(0), fits_in(&open)), Some(FormationId(0)));
        // Into the corridor: at once to the line.
        assert_eq!(sel.choose(&templates, FormationId(0), fits_in(&corridor)), Some(FormationId(1)));
        // Out again: the square only after three consecutive fits.
        assert_eq!(sel.choose(&templates, FormationId(1), fits_in(&open)), Some(FormationId(1)));
        assert_eq!(sel.choose(&templates, FormationId(1), fits_in(&open)), Some(FormationId(1)));
        assert_eq!(sel.choose(&templates, FormationId(1), fits_in(&open)), Some(FormationId(0)));
        // Nothing fits in a 0.1 m slot: goal seeking.
        let slot = HPolytope::from_box(&Vec3::new(-5.0, -0.05, 0.0), &Vec3::new(5.0, 0.05, 2.0));
        assert_eq!(sel.choose(&templates, FormationId(1), fits_in(&slot)), None);
        // Under a ceiling at the line's priority the square is not taken back while the line
        // fits, however often the square fits too; when the line no longer fits, it is.
        let mut sel = FormationSelector { ceiling: Some(line.priority), ..FormationSelector::new(1) };
        for _ in 0..5 {
            assert_eq!(sel.choose(&templates, FormationId(1), fits_in(&open)), Some(FormationId(1)));
        }
        assert_eq!(sel.choose(&templates, FormationId(1), |f| f == FormationId(0)), Some(FormationId(0)));
        sel.ceiling = None;
        assert_eq!(sel.choose(&templates, FormationId(1), fits_in(&open)), Some(FormationId(0)));
    }

    #[test]
    fn spacing_and_slots() {
        let f = FormationTemplate {
            name: "square".into(),
            priority: 2,
            offsets: vec![
                Vec3::new(0.5, 0.5, 0.0),
                Vec3::new(-0.5, 0.5, 0.0),
                Vec3::new(-0.5, -0.5, 0.0),
                Vec3::new(0.5, -0.5, 0.0),
            ],
        };
        assert!((f.min_slot_spacing() - 1.0).abs() < 1e-15);
        assert_eq!(f.slots(&Vec3::new(1.0, 0.0, 0.0))[1], Vec3::new(0.5, 0.5, 0.0));
    }
}
