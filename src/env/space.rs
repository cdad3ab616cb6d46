//! Box spaces with bounds, as gymnasium's `Box`.

use serde::{Deserialize, Serialize};

/// A box of actions or observations: each dimension bounded by `low[i]..=high[i]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxSpace {
    /// Per dimension, the lower bound (may be `-inf`).
    pub low: Vec<f64>,
    /// Per dimension, the upper bound (may be `inf`).
    pub high: Vec<f64>,
}

impl BoxSpace {
    /// A box with these bounds; panics if their lengths differ.
    pub fn new(low: Vec<f64>, high: Vec<f64>) -> Self {
        assert_eq!(low.len(), high.len(), "space bounds differ in length");
        BoxSpace { low, high }
    }

    /// The same bound on every dimension.
    pub fn uniform(dim: usize, low: f64, high: f64) -> Self {
        BoxSpace::new(vec![low; dim], vec![high; dim])
    }

    /// The number of dimensions.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Whether `x` has the box's width and every entry lies within its bounds.
    pub fn contains(&self, x: &[f64]) -> bool {
        x.len() == self.dim()
            && x.iter()
                .zip(self.low.iter().zip(&self.high))
                .all(|(v, (lo, hi))| *v >= *lo && *v <= *hi)
    }

    /// Clamps `x` into the box in place.
    pub fn clip(&self, x: &mut [f64]) {
        for (v, (lo, hi)) in x.iter_mut().zip(self.low.iter().zip(&self.high)) {
            *v = v.clamp(*lo, *hi);
        }
    }
}
