//! The collector every section's checks report to.

use crate::scenario::Range;

/// Collects the first failed check: a scenario reports one problem at a time.
#[derive(Default)]
pub(super) struct Validator {
    pub(super) first: Option<(String, String)>,
}

impl Validator {
    pub(super) fn check(&mut self, field: &str, ok: bool, reason: &str) {
        if !ok && self.first.is_none() {
            self.first = Some((field.to_string(), reason.to_string()));
        }
    }
    pub(super) fn positive(&mut self, field: &str, x: f64) {
        self.check(
            field,
            x.is_finite() && x > 0.0,
            &format!("must be positive and finite, got {x}"),
        );
    }
    pub(super) fn non_negative(&mut self, field: &str, x: f64) {
        self.check(
            field,
            x.is_finite() && x >= 0.0,
            &format!("must be non-negative and finite, got {x}"),
        );
    }
    pub(super) fn at_most(&mut self, field: &str, x: f64, max: f64, unit: &str) {
        self.check(
            field,
            x <= max,
            &format!("must be at most {max} {unit}, got {x}"),
        );
    }
    pub(super) fn range(&mut self, field: &str, r: Range) {
        self.check(
            field,
            r.min.is_finite() && r.max.is_finite() && r.min <= r.max,
            &format!(
                "must be [min, max] with min <= max, got [{}, {}]",
                r.min, r.max
            ),
        );
    }
    pub(super) fn finish(self) -> Result<(), (String, String)> {
        match self.first {
            None => Ok(()),
            Some(e) => Err(e),
        }
    }
}
