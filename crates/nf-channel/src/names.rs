//! Names of option enums (objectives, TTD updates, bounds, presets, figures): one list per enum,
//! from which parsing, printing, the command line's possible values and the error messages all
//! come (docs/decisions.md, "Option names").
//!
//! An enum states its values once, as `ALL` and `name()`, and [`impl_named!`](crate::impl_named)
//! derives [`Named`], [`std::str::FromStr`] and [`std::fmt::Display`] from them:
//!
//! ```
//! #[derive(Debug, Clone, Copy, PartialEq)]
//! enum Colour { Red, Blue }
//! impl Colour {
//!     const ALL: [Colour; 2] = [Colour::Red, Colour::Blue];
//!     fn name(self) -> &'static str { match self { Colour::Red => "red", Colour::Blue => "blue" } }
//! }
//! nf_channel::impl_named!(Colour);
//!
//! assert_eq!("blue".parse::<Colour>(), Ok(Colour::Blue));
//! let e = "green".parse::<Colour>().unwrap_err();
//! assert_eq!(e.to_string(), "unknown \"green\"; expected red or blue");
//! assert_eq!(Colour::Red.to_string(), "red");
//! ```

/// An enum with a fixed list of named values.
pub trait Named: Sized + Copy + 'static {
    /// Every value, in the order they are listed to users.
    fn all() -> &'static [Self];

    /// The value's name (kebab-case, as typed on the command line and in files).
    fn label(self) -> &'static str;

    /// The value named `name`, if any.
    fn from_label(name: &str) -> Option<Self> {
        Self::all().iter().copied().find(|v| v.label() == name)
    }

    /// Every name, in order.
    fn labels() -> Vec<&'static str> {
        Self::all().iter().map(|v| v.label()).collect()
    }

    /// Parses `name`, or says which names exist.
    fn parse_label(name: &str) -> Result<Self, UnknownName> {
        Self::from_label(name)
            .ok_or_else(|| UnknownName { given: name.to_string(), expected: Self::labels() })
    }
}

/// A name that is not one of an enum's values; its message lists the values.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownName {
    /// What was given.
    pub given: String,
    /// The names that exist, in order.
    pub expected: Vec<&'static str>,
}

impl UnknownName {
    /// The list of names as a sentence: `a, b or c`.
    pub fn expected_text(&self) -> String {
        match self.expected.split_last() {
            None => String::new(),
            Some((last, [])) => (*last).to_string(),
            Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        }
    }
}

impl std::fmt::Display for UnknownName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "unknown {:?}; expected {}", self.given, self.expected_text())
    }
}

impl std::error::Error for UnknownName {}

/// Derives [`Named`], `FromStr` (error: [`UnknownName`]) and `Display` for an enum from its
/// associated `ALL` array (or the constant array given as a second argument) and its
/// `name(self) -> &'static str` method.
#[macro_export]
macro_rules! impl_named {
    ($t:ty) => {
        $crate::impl_named!($t, <$t>::ALL);
    };
    ($t:ty, $all:expr) => {
        impl $crate::names::Named for $t {
            fn all() -> &'static [Self] {
                const ALL: &[$t] = &$all;
                ALL
            }
            fn label(self) -> &'static str {
                self.name()
            }
        }

        impl ::std::str::FromStr for $t {
            type Err = $crate::names::UnknownName;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                <$t as $crate::names::Named>::parse_label(s)
            }
        }

        impl ::std::fmt::Display for $t {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}
