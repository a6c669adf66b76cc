//! One name table per option enum ([`Readout`](super::vqc::Readout),
//! [`GradMethod`](super::quantum::GradMethod)), shared by `Display`, `FromStr`
//! and the list of possible values a command line shows.
//!
//! The names are the enums' serde names (`#[serde(rename_all = "kebab-case")]`);
//! the unit tests check that both agree, because `config.json` files already
//! on disk hold these strings.

/// `"a"`, `"a" or "b"`, `"a", "b" or "c"`: the valid names for an error message.
pub(crate) fn expected_list(names: &[&str]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
    match quoted.split_last() {
        None => String::new(),
        Some((last, [])) => last.clone(),
        Some((last, init)) => format!("{} or {last}", init.join(", ")),
    }
}

/// Implements `ALL`, `names()`, `as_str`, `Display` and `FromStr` for a
/// fieldless enum from one `Variant => "name"` table, so the names are
/// written once. `$what` names the option in the parse error
/// (`unknown readout "x" (expected "z0", "z-all" or "per-action")`).
macro_rules! named_variants {
    ($ty:ident, $what:literal, { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            /// Every variant, in declaration order.
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];

            /// The serde / command-line name of every variant, in the order of
            /// [`Self::ALL`] (what a CLI lists as possible values).
            pub fn names() -> &'static [&'static str] {
                &[$($name),+]
            }

            /// The serde / command-line name.
            pub fn as_str(self) -> &'static str {
                match self {
                    $($ty::$variant => $name),+
                }
            }
        }

        impl ::std::fmt::Display for $ty {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl ::std::str::FromStr for $ty {
            type Err = String;
            /// Parses a name of [`Self::names`]; the error lists the valid ones.
            fn from_str(s: &str) -> Result<Self, String> {
                match s {
                    $($name => Ok($ty::$variant),)+
                    _ => Err(format!(
                        concat!("unknown ", $what, " {:?} (expected {})"),
                        s,
                        $crate::policy::names::expected_list($ty::names())
                    )),
                }
            }
        }
    };
}

pub(crate) use named_variants;

#[cfg(test)]
mod tests {
    use super::expected_list;
    use crate::policy::quantum::GradMethod;
    use crate::policy::vqc::Readout;

    #[test]
    fn expected_list_reads_as_a_sentence() {
        assert_eq!(expected_list(&[]), "");
        assert_eq!(expected_list(&["a"]), "\"a\"");
        assert_eq!(expected_list(&["a", "b"]), "\"a\" or \"b\"");
        assert_eq!(expected_list(&["a", "b", "c"]), "\"a\", \"b\" or \"c\"");
    }

    /// The name table and serde's derived names must never drift apart.
    fn names_agree_with_serde<T>(all: &[T], names: &[&str])
    where
        T: serde::Serialize + serde::de::DeserializeOwned + std::str::FromStr + ToString,
        T: PartialEq + std::fmt::Debug,
        <T as std::str::FromStr>::Err: std::fmt::Debug,
    {
        assert_eq!(all.len(), names.len());
        for (v, n) in all.iter().zip(names) {
            assert_eq!(serde_json::to_string(v).unwrap(), format!("{n:?}"));
            assert_eq!(&serde_json::from_str::<T>(&format!("{n:?}")).unwrap(), v);
            assert_eq!(&n.parse::<T>().unwrap(), v);
            assert_eq!(&v.to_string(), n);
        }
    }

    #[test]
    fn readout_and_grad_names() {
        assert_eq!(Readout::names(), ["z0", "z-all", "per-action"]);
        assert_eq!(GradMethod::names(), ["adjoint", "parameter-shift"]);
        names_agree_with_serde(Readout::ALL, Readout::names());
        names_agree_with_serde(GradMethod::ALL, GradMethod::names());
        assert_eq!(
            "zall".parse::<Readout>().unwrap_err(),
            "unknown readout \"zall\" (expected \"z0\", \"z-all\" or \"per-action\")"
        );
        assert_eq!(
            "shift".parse::<GradMethod>().unwrap_err(),
            "unknown gradient method \"shift\" (expected \"adjoint\" or \"parameter-shift\")"
        );
    }
}
