//! A walk over every number of the raw TOML document, before serde sees it:
//! NaN and ±inf are rejected wherever they appear (gravity, axes, masses,
//! action levels, gains, init ranges, bounds, reward weights, noise defaults,
//! `[defaults.train]`, …), and so is any magnitude rapier's `f32` cannot hold.
//! One generic walk rather than a check per field, so a field added to the
//! schema later is covered without anyone remembering to.

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::Ctx;
use crate::plant::spec::SpecError;

/// Fields that become a rapier body's size or mass: a positive value so small
/// that it rounds to 0 in `f32` would build a degenerate body silently.
const F32_SIZES: &[&str] = &["mass", "inertia", "radius", "half_extents", "half_height"];

impl Ctx<'_> {
    /// Checks every float of the document; the error gives the key path and line.
    pub(super) fn finite_numbers(&self) -> Result<(), SpecError> {
        // A document that does not parse is reported by serde with its own span.
        let Ok(doc) = DeTable::parse(self.text) else {
            return Ok(());
        };
        self.walk_table(doc.get_ref(), "")
    }

    fn walk_table(&self, t: &DeTable<'_>, path: &str) -> Result<(), SpecError> {
        for (k, v) in t {
            let key = k.get_ref().as_ref();
            let p = if path.is_empty() {
                key.to_string()
            } else {
                format!("{path}.{key}")
            };
            self.walk_value(v, &p, key)?;
        }
        Ok(())
    }

    fn walk_value(&self, v: &Spanned<DeValue<'_>>, path: &str, key: &str) -> Result<(), SpecError> {
        match v.get_ref() {
            DeValue::Float(f) => {
                let x: f64 = f.as_str().replace('_', "").parse().unwrap_or(f64::NAN);
                let small = x != 0.0 && x.abs() < f32::MIN_POSITIVE as f64;
                if !x.is_finite() {
                    return Err(self.err(
                        v.span(),
                        format!("field `{path}` must be a finite number, got {}", f.as_str()),
                    ));
                }
                if x.abs() > f32::MAX as f64 || (small && F32_SIZES.contains(&key)) {
                    return Err(self.err(
                        v.span(),
                        format!(
                            "field `{path}` = {x} is outside the f32 range the physics engine computes in \
                             (|x| between {:e} and {:e})",
                            f32::MIN_POSITIVE,
                            f32::MAX
                        ),
                    ));
                }
                Ok(())
            }
            DeValue::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    self.walk_value(x, &format!("{path}[{i}]"), key)?;
                }
                Ok(())
            }
            DeValue::Table(t) => self.walk_table(t, path),
            _ => Ok(()),
        }
    }
}
