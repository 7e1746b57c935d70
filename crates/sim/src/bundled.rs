//! The object scenes and object sets bundled with the crate (`crates/sim/data/objects/`),
//! compiled into the library so that an installed binary or wheel needs no checkout.
//!
//! A bundled set's entries name files relative to the set, as a set file's do; they resolve
//! to the bundled scenes, so `ObjectSet::bundled("bench")` and
//! `ObjectSet::from_file("crates/sim/data/objects/bench.toml")` hold the same scenes (their
//! `source` labels differ: `bundled 'soda_can'` against the file's path).
//!
//! ```
//! use tg_sim::{ObjectSet, ObjectSpec};
//! let can = ObjectSpec::bundled("soda_can_backstop").unwrap();
//! assert_eq!(can.name, "soda_can_backstop");
//! let bench = ObjectSet::bundled("bench").unwrap();
//! assert!(bench.entries.iter().any(|e| e.object == can));
//! // A bundled name or a path, as the command line's `--object` takes it.
//! assert_eq!(ObjectSpec::from_name_or_file("soda_can_backstop").unwrap(), can);
//! ```

use std::path::Path;

use crate::{ObjectSet, ObjectSpec, SimError};

/// `(name, text)` of every bundled scene: the file stem and the file.
/// `crates/sim/tests/objects.rs` checks that this lists every scene file of the directory.
const OBJECTS: &[(&str, &str)] = &[
    ("ball", include_str!("../data/objects/ball.toml")),
    ("bottle", include_str!("../data/objects/bottle.toml")),
    ("box", include_str!("../data/objects/box.toml")),
    ("can_large", include_str!("../data/objects/can_large.toml")),
    ("can_slim", include_str!("../data/objects/can_slim.toml")),
    ("soda_can", include_str!("../data/objects/soda_can.toml")),
    (
        "soda_can_backstop",
        include_str!("../data/objects/soda_can_backstop.toml"),
    ),
    (
        "soda_can_empty",
        include_str!("../data/objects/soda_can_empty.toml"),
    ),
    (
        "soda_can_from_above",
        include_str!("../data/objects/soda_can_from_above.toml"),
    ),
    (
        "soda_can_heavy",
        include_str!("../data/objects/soda_can_heavy.toml"),
    ),
    (
        "soda_can_high_friction",
        include_str!("../data/objects/soda_can_high_friction.toml"),
    ),
];

/// `(name, text)` of every bundled object set.
const SETS: &[(&str, &str)] = &[
    ("bench", include_str!("../data/objects/bench.toml")),
    (
        "bench_small",
        include_str!("../data/objects/bench_small.toml"),
    ),
];

/// The label a bundled file is parsed under, which errors and [`ObjectSpec::source`] show.
fn label(name: &str) -> String {
    format!("bundled '{name}'")
}

fn unknown(
    what: &'static str,
    name: &str,
    table: &'static [(&'static str, &'static str)],
) -> SimError {
    SimError::UnknownBundled {
        what,
        name: name.to_string(),
        available: names(table).collect::<Vec<_>>().join(", "),
    }
}

fn names(table: &'static [(&'static str, &'static str)]) -> impl Iterator<Item = &'static str> {
    table.iter().map(|(name, _)| *name)
}

fn text(table: &'static [(&'static str, &'static str)], name: &str) -> Option<&'static str> {
    table.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// Whether a command-line argument names a bundled file rather than a path: it has no
/// directory separator and no extension. Such a name that is not bundled is an error listing
/// the bundled names, not a "file not found" for a file nobody meant.
fn is_a_name(arg: &str) -> bool {
    let path = Path::new(arg);
    path.extension().is_none() && path.components().count() == 1
}

impl ObjectSpec {
    /// Names of the bundled scenes (file stems of `crates/sim/data/objects/`, without the sets).
    pub fn bundled_names() -> impl Iterator<Item = &'static str> {
        names(OBJECTS)
    }

    /// A bundled scene by name, e.g. `soda_can_backstop`; its `source` is `bundled '<name>'`.
    ///
    /// # Errors
    /// [`SimError::UnknownBundled`] listing the bundled names.
    pub fn bundled(name: &str) -> Result<Self, SimError> {
        let toml = text(OBJECTS, name).ok_or_else(|| unknown("object", name, OBJECTS))?;
        Self::from_toml_str(toml, &label(name))
    }

    /// A bundled scene's name (no separator, no extension) or an object file's path.
    ///
    /// # Errors
    /// As [`ObjectSpec::bundled`] for a name, as [`ObjectSpec::from_file`] for a path.
    pub fn from_name_or_file(arg: impl AsRef<Path>) -> Result<Self, SimError> {
        let path = arg.as_ref();
        match path.to_str().filter(|s| is_a_name(s)) {
            Some(name) => Self::bundled(name),
            None => Self::from_file(path),
        }
    }
}

impl ObjectSet {
    /// Names of the bundled object sets: `bench` (every scene, 10 episodes each) and
    /// `bench_small`.
    pub fn bundled_names() -> impl Iterator<Item = &'static str> {
        names(SETS)
    }

    /// A bundled set by name; its entries are bundled scenes.
    ///
    /// # Errors
    /// [`SimError::UnknownBundled`] for the set's name; the set reader's field errors.
    pub fn bundled(name: &str) -> Result<Self, SimError> {
        let toml = text(SETS, name).ok_or_else(|| unknown("object set", name, SETS))?;
        Self::parse_with(toml, &label(name), |file| {
            // Entries name files relative to the set: `soda_can.toml` is the scene `soda_can`.
            let stem = file.strip_suffix(".toml").unwrap_or(file);
            match text(OBJECTS, stem) {
                Some(_) => ObjectSpec::bundled(stem),
                None => Err(unknown("object", file, OBJECTS)),
            }
        })
    }

    /// A bundled set's name (no separator, no extension) or a set file's path.
    ///
    /// # Errors
    /// As [`ObjectSet::bundled`] for a name, as [`ObjectSet::from_file`] for a path.
    pub fn from_name_or_file(arg: impl AsRef<Path>) -> Result<Self, SimError> {
        let path = arg.as_ref();
        match path.to_str().filter(|s| is_a_name(s)) {
            Some(name) => Self::bundled(name),
            None => Self::from_file(path),
        }
    }
}
