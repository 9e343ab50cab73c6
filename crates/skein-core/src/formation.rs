//! Formation templates with priorities (Sect. 2.2 "Formations", Sect. 3.2 step 5, Fig. 6).
//!
//! A template f is a list of offsets Δp_i^f (m, world frame) of each follower's slot relative to
//! the reference point c^f (the virtual leader's position): p_i^f = c^f + Δp_i^f. Slot i belongs
//! to follower i (the paper's fixed slot indices). Templates carry a priority; a larger number is
//! preferred when the team chooses which formation to fly (used from the framework issue on).

use serde::{Deserialize, Serialize};

use crate::dynamics::Vec3;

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
}

#[cfg(test)]
mod tests {
    use super::*;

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
