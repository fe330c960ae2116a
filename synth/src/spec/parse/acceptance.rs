//! The `[acceptance]` section.

use toml::de::DeTable;

use super::super::acceptance::{AcceptanceSpec, CRITERIA};
use super::walker::{Walker, get};

impl Walker {
    /// The `[acceptance]` table: every key a criterion, every value finite and positive.
    pub(super) fn acceptance(&mut self, t: &DeTable<'_>) -> AcceptanceSpec {
        self.known_keys(t, "acceptance", CRITERIA);
        let mut spec = AcceptanceSpec::default();
        for name in CRITERIA {
            let Some(v) = get(t, name) else { continue };
            let field = format!("acceptance.{name}");
            let Some(x) = self.number(&field, v) else {
                continue;
            };
            if x.is_finite() && x > 0.0 {
                spec.criteria.push((name, x));
            } else {
                self.error(
                    &field,
                    v.span(),
                    format!(
                        "found {x}, expected a finite positive number in the criterion's unit (the value `{name}` is judged at)"
                    ),
                );
            }
        }
        spec
    }
}
