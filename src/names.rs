//! The one rule for every name that becomes part of a path.
//!
//! Plant names, matrix names, agent names, sweep and challenge names and
//! `cpsbench train --exp` end up as directory or file names under an output
//! folder (`<out>/cells/<plant>__<agent>__s<seed>__n<σ>/`, `results/<matrix>/`,
//! `<out>/<exp>/`). A name with a `/`, a `..`, a leading `/` or a NUL would put
//! files outside that folder, and a rerun that clears a cell's directory would
//! delete whatever the name points at. So every such name is checked here, at
//! load, against one allow-list: the same characters for every kind of name.

/// Longest name, in bytes: long enough for `vqc-reupload+critic@quantinuum_h2_1`,
/// short enough that a cell directory's name (plant, agent, seed and σ joined)
/// stays far below file systems' 255-byte limit.
pub const MAX_NAME_BYTES: usize = 64;

/// The rule in words, for error messages.
pub const RULE: &str = "1-64 letters, digits and . _ - + @, not starting with `.`, without `__` (it separates the parts of a cell's name)";

/// Why `name` cannot become part of a path, or `Ok`.
///
/// Allowed: ASCII letters, digits and `. _ - + @`, 1 to [`MAX_NAME_BYTES`]
/// bytes, not starting with `.` (no `.`, `..` or hidden entries) and without
/// `__`, which joins the parts of a cell key: with it, plant `a__b` and agent
/// `c` would share a directory with plant `a` and agent `b__c`.
pub fn check(name: &str) -> Result<(), String> {
    let ok_char = |c: char| c.is_ascii_alphanumeric() || "._-+@".contains(c);
    if name.is_empty() {
        return Err("is empty".into());
    }
    if name.len() > MAX_NAME_BYTES {
        return Err(format!("is {} bytes long", name.len()));
    }
    if let Some(c) = name.chars().find(|c| !ok_char(*c)) {
        return Err(format!("contains {c:?}"));
    }
    if name.starts_with('.') {
        return Err("starts with `.`".into());
    }
    if name.contains("__") {
        return Err("contains `__`".into());
    }
    Ok(())
}

/// [`check`] with a whole message: `what` names the field (`[plant] name`,
/// `agent name`), `source` the file or flag it came from.
pub fn check_field(name: &str, what: &str, source: &str) -> anyhow::Result<()> {
    check(name).map_err(|why| {
        anyhow::anyhow!("{source}: {what} {name:?} {why}, and it becomes a folder name; use {RULE}")
    })
}

/// Checks that `part` is exactly one ordinary path component (not empty, no
/// separator, not `.` or `..`, not absolute), so `dir.join(part)` stays in
/// `dir`. The last line of defence for names built from checked parts.
pub fn check_component(part: &str) -> anyhow::Result<()> {
    use std::path::{Component, Path};
    let mut parts = Path::new(part).components();
    let one = matches!(parts.next(), Some(Component::Normal(p)) if p == part);
    if !one || parts.next().is_some() || part.contains(['/', '\\', '\0']) {
        anyhow::bail!("{part:?} is not a single folder name");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_kinds_of_names_pass() {
        for n in [
            "cartpole",
            "double-cartpole",
            "mlp-64+critic",
            "vqc-reupload@ibm_fez",
            "paper-sweeps",
            "pole_length",
            "v1.2",
        ] {
            assert_eq!(check(n), Ok(()), "{n}");
        }
    }

    #[test]
    fn names_that_escape_or_collide_are_refused() {
        let long = "a".repeat(MAX_NAME_BYTES + 1);
        for n in [
            "",
            ".",
            "..",
            "../../x",
            "/tmp/x",
            "a/b",
            "a\\b",
            ".hidden",
            "a\0b",
            "a b",
            "a__b",
            "é",
            long.as_str(),
        ] {
            assert!(check(n).is_err(), "{n:?} passed");
        }
        assert!(check(&"a".repeat(MAX_NAME_BYTES)).is_ok());
        for p in ["", ".", "..", "/x", "a/b", "a/..", "a\\b"] {
            assert!(check_component(p).is_err(), "{p:?} passed");
        }
        assert!(check_component("cartpole__mlp-64__s0__n0").is_ok());
    }

    #[test]
    fn the_message_names_source_field_and_rule() {
        let e = check_field("../x", "[plant] name", "envs/p.toml").unwrap_err();
        let s = e.to_string();
        assert!(
            s.starts_with("envs/p.toml: [plant] name \"../x\" contains '/'"),
            "{s}"
        );
        assert!(s.contains(RULE), "{s}");
    }
}
