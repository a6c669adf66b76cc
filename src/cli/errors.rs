//! Library errors name config fields (`lr`, `sigma`, `obs_noise`); on the
//! command line the user typed flags, so this layer says `--lr`, `--noise`,
//! `--obs-noise` for values that came from flags.

use cpsbench::noise::FieldError;
use cpsbench::train::resolve::{COMMAND_LINE_SOURCE, ResolveError};

/// Rewrites a field name at the start of `msg` (`field: …`, `` `field` …``) into its flag.
fn rename_leading(msg: &str, table: &[(&str, &str)]) -> Option<String> {
    for (field, flag) in table {
        for prefix in [format!("`{field}`"), (*field).to_string()] {
            if let Some(rest) = msg.strip_prefix(&prefix)
                && (rest.starts_with(' ') || rest.starts_with(':'))
            {
                return Some(format!("{flag}{rest}"));
            }
        }
    }
    None
}

/// For errors from noise settings given as flags: the library's
/// [`FieldError`] names a `NoiseConfig` field; this names the flag.
pub fn noise_flags(e: anyhow::Error) -> anyhow::Error {
    match e.downcast_ref::<FieldError>() {
        Some(f) if f.field == "sigma" => anyhow::anyhow!("--noise {}", f.message),
        Some(f) if f.field == "faults" => anyhow::anyhow!("--fault: {}", f.message),
        Some(f) if f.field == "disturbances" => anyhow::anyhow!("--disturb: {}", f.message),
        Some(f) if f.field == "perturbations" => anyhow::anyhow!("--perturb: {}", f.message),
        Some(f) if f.field == "level" => anyhow::anyhow!("--level: {}", f.message),
        Some(f) => anyhow::anyhow!("--{}: {}", f.field.replace('_', "-"), f.message),
        None => e,
    }
}

/// For errors of a value given as flag `--flag`: `field …` becomes `--flag …`.
pub fn flag(e: anyhow::Error, field: &str, flag: &str) -> anyhow::Error {
    let msg = format!("{e:#}");
    match rename_leading(&msg, &[(field, flag)]) {
        Some(m) => anyhow::anyhow!(m),
        None => e,
    }
}

/// The text printed for a failed command.
pub fn for_humans(e: &anyhow::Error) -> String {
    if let Some(ResolveError::Invalid { layer, error }) = e.downcast_ref::<ResolveError>()
        && layer == COMMAND_LINE_SOURCE
    {
        return format!(
            "--{} {}, got {}",
            error.field.replace('_', "-"),
            error.rule,
            error.value
        );
    }
    if let Some(ResolveError::Type {
        layer,
        field,
        message,
    }) = e.downcast_ref::<ResolveError>()
        && layer == COMMAND_LINE_SOURCE
    {
        return format!("--{}: {message}", field.replace('_', "-"));
    }
    format!("{e:#}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_become_flags() {
        let e = noise_flags(anyhow::Error::new(FieldError {
            field: "sigma",
            message: "σ must be a finite number ≥ 0, got -1".into(),
        }));
        assert_eq!(
            e.to_string(),
            "--noise σ must be a finite number ≥ 0, got -1"
        );
        let e = noise_flags(anyhow::Error::new(FieldError {
            field: "obs_noise",
            message: "expected 1 or 4 values, got 2".into(),
        }));
        assert_eq!(e.to_string(), "--obs-noise: expected 1 or 4 values, got 2");
        let e = flag(anyhow::anyhow!("s_max: no"), "s_max", "--s-max");
        assert_eq!(e.to_string(), "--s-max: no");
        // Only a leading field is renamed, and only a whole word.
        let e = flag(anyhow::anyhow!("s_maxima: no"), "s_max", "--s-max");
        assert_eq!(e.to_string(), "s_maxima: no");
    }
}
