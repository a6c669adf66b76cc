//! Fixed-length arrays (`gravity = [gx, gy]`, `position`, `axis`, `bounds`,
//! …) must have exactly their length. The `toml` crate fills a `[f64; 2]`
//! from the first two elements of a longer array and drops the rest without a
//! word, so `gravity = [0, -9.81, 5]` would load as `[0, -9.81]`. Rather than a
//! custom deserialiser on every such field, the parsed file is serialised back
//! and every array of the raw document is compared with the one serde kept at
//! the same path: one generic check that covers fields added later too.

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::Ctx;
use crate::plant::spec::SpecError;
use crate::plant::spec::schema::PlantFile;

impl Ctx<'_> {
    /// Refuses an array longer than the field it fills; the error gives the
    /// key path, the line and both lengths.
    pub(super) fn array_lengths(&self, f: &PlantFile) -> Result<(), SpecError> {
        let (Ok(doc), Ok(kept)) = (DeTable::parse(self.text), toml::Value::try_from(f)) else {
            // A file that does not parse was reported by serde already.
            return Ok(());
        };
        match &kept {
            toml::Value::Table(k) => self.compare_table(doc.get_ref(), k, ""),
            _ => Ok(()),
        }
    }

    fn compare_table(
        &self,
        raw: &DeTable<'_>,
        kept: &toml::Table,
        path: &str,
    ) -> Result<(), SpecError> {
        for (k, v) in raw {
            let key = k.get_ref().as_ref();
            let Some(kv) = kept.get(key) else { continue };
            let p = if path.is_empty() {
                key.to_string()
            } else {
                format!("{path}.{key}")
            };
            self.compare_value(v, kv, &p)?;
        }
        Ok(())
    }

    fn compare_value(
        &self,
        raw: &Spanned<DeValue<'_>>,
        kept: &toml::Value,
        path: &str,
    ) -> Result<(), SpecError> {
        match (raw.get_ref(), kept) {
            (DeValue::Array(a), toml::Value::Array(b)) => {
                if a.len() > b.len() {
                    return Err(self.err(
                        raw.span(),
                        format!(
                            "field `{path}` takes {} value(s), got {}: {}",
                            b.len(),
                            a.len(),
                            if b.len() == 2 {
                                "write it as [a, b]"
                            } else {
                                "remove the extra ones"
                            }
                        ),
                    ));
                }
                for (i, (x, y)) in a.iter().zip(b).enumerate() {
                    self.compare_value(x, y, &format!("{path}[{i}]"))?;
                }
                Ok(())
            }
            (DeValue::Table(t), toml::Value::Table(u)) => self.compare_table(t, u, path),
            _ => Ok(()),
        }
    }
}
