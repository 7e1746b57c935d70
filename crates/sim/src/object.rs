//! Objects and object sets from TOML files (bundled: `crates/sim/data/objects/`), validated field by field.
//!
//! A scene is reproducible from (object file, seed): the file fixes the object (shape, size,
//! mass, friction), the fixtures (table friction, an optional backstop wall) and the
//! *distribution* of start poses of the hand relative to the object; the seed draws one start
//! pose from it. The format is documented in `docs/SIMULATION.md` and by the files themselves.
//!
//! ```
//! use tg_sim::ObjectSpec;
//! let text = r#"
//! name = "can"
//! category = "hard"
//! [object]
//! shape = "cylinder"
//! radius = 0.033
//! height = 0.122
//! mass = 0.35
//! [friction]
//! table = 0.5
//! hand = 0.9
//! [approach]
//! direction = "horizontal"
//! gap = [0.025, 0.035]
//! lateral = [-0.01, 0.01]
//! "#;
//! let spec = ObjectSpec::from_toml_str(text, "can.toml").unwrap();
//! let a = spec.sample_start(7);
//! assert_eq!(a, spec.sample_start(7)); // same seed, same start
//! assert!(a.gap >= 0.025 && a.gap <= 0.035);
//! ```

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use toml::{Table, Value};

use crate::error::SimError;
use limits::{
    APPROACH_YAW, BACKSTOP_GAP, BOX_EDGE, FRICTION, GAP, HAND_HEIGHT, HEIGHT, MASS,
    MAX_PLACEMENT_REACH, MAX_SET_COUNT, MAX_SET_ENTRIES, OFFSET, PLACEMENT, RADIUS, YAW,
};

/// The shape of an object. Cylinders, boxes and bottles stand upright on the table (axis =
/// world z); sizes in metres.
#[derive(Clone, Debug, PartialEq)]
pub enum ObjectShape {
    /// An upright cylinder (a can).
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Height, m.
        height: f64,
    },
    /// A box; `size` is the full edge lengths along its local x, y, z (z up). At yaw 0 its
    /// local x axis points along the approach direction.
    Box {
        /// Edge lengths, m.
        size: [f64; 3],
    },
    /// A ball.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
    /// A bottle: a body cylinder with a narrower neck cylinder on top.
    Bottle {
        /// Body radius, m.
        radius: f64,
        /// Total height (body + neck), m.
        height: f64,
        /// Neck radius, m (< radius).
        neck_radius: f64,
        /// Neck length, m (< height).
        neck_height: f64,
    },
}

impl ObjectShape {
    /// Height of the object's top above the table, m.
    pub fn height(&self) -> f64 {
        match self {
            ObjectShape::Cylinder { height, .. } | ObjectShape::Bottle { height, .. } => *height,
            ObjectShape::Box { size } => size[2],
            ObjectShape::Sphere { radius } => 2.0 * radius,
        }
    }

    /// Distance from the object's vertical axis to its surface facing the approach (at yaw 0),
    /// m: the radius of round objects, half the x size of a box.
    pub fn depth(&self) -> f64 {
        match self {
            ObjectShape::Cylinder { radius, .. }
            | ObjectShape::Bottle { radius, .. }
            | ObjectShape::Sphere { radius } => *radius,
            ObjectShape::Box { size } => 0.5 * size[0],
        }
    }
}

/// What the paper's 2.5 N contact-force regulation can achieve on this object: the set-point
/// f_z = -1/α_vz = -2.5 N of its Sec. IV-B (experimental results) is reached only against an
/// object that can take that push (a heavy or supported one, or one pressed onto the table
/// from above), where a free light object slides, tips or is pushed away. The benchmark
/// reports both classes separately.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    /// The environment can take 2.5 N: a heavy or supported object, or pressed onto the table.
    Attainable,
    /// It cannot: the object slides, tips or is pushed away.
    Hard,
}

/// Where the hand comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ApproachDirection {
    /// Hand z horizontal, pointing at the object's axis; fingers close horizontally.
    Horizontal,
    /// Hand z pointing down at the object's top; the hand presses the object onto the table.
    Above,
}

/// A uniform range `[lo, hi]`; `lo == hi` is a fixed value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Range {
    /// A fixed value.
    pub fn fixed(v: f64) -> Self {
        Range { lo: v, hi: v }
    }

    fn sample(&self, rng: &mut Pcg64) -> f64 {
        if self.hi > self.lo {
            rng.random_range(self.lo..=self.hi)
        } else {
            self.lo
        }
    }
}

/// Coulomb friction coefficients of the pairs that matter (each is the pair's coefficient).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction {
    /// Object on the table.
    pub table: f64,
    /// Object against the fingers.
    pub fingers: f64,
    /// Object against the palm (link 6).
    pub palm: f64,
    /// Object against the backstop wall.
    pub backstop: f64,
}

/// The distribution of the hand's start pose relative to the object.
///
/// All offsets are in the hand frame at the nominal start (z = approach, x = closing
/// direction): `gap` is the palm-to-object distance along z, `lateral` the object's offset along
/// x, `vertical` along y; `yaw` turns the object about the world vertical (boxes), and
/// `approach_yaw` turns the hand's approach direction about the vertical through the hand
/// (misalignment).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Approach {
    /// Horizontal or from above.
    pub direction: ApproachDirection,
    /// Horizontal approach: height of the hand axis above the table, m (default: the
    /// object's mid-height). From above: unused.
    pub height: Option<f64>,
    /// Palm-to-object gap, m.
    pub gap: Range,
    /// Lateral offset along the closing direction, m.
    pub lateral: Range,
    /// Offset along hand y, m.
    pub vertical: Range,
    /// Object yaw about the vertical, rad.
    pub yaw: Range,
    /// Hand approach-direction misalignment about the vertical, rad.
    pub approach_yaw: Range,
}

/// Where the object stands on the table and where the hand comes from, in the robot base frame
/// (the base stands on the table, z up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// x of the object's vertical axis, m.
    pub x: f64,
    /// y of the object's vertical axis, m.
    pub y: f64,
    /// Nominal approach direction (azimuth of hand z for a horizontal approach, of hand y from
    /// above) about the base z axis, rad; 0 = base +x.
    pub heading: f64,
}

/// A fixed wall right behind the object (on the far side from the hand).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Backstop {
    /// Gap between the object's far side and the wall, m.
    pub gap: f64,
    /// Height of the wall above the table, m (default 0.2). A low stop rail takes the push at
    /// the object's foot and leaves the fingertips, which reach past the object's far side,
    /// free to close.
    pub height: f64,
}

/// A documented range of an object-file field: `lo <= value <= hi` (`docs/RELIABILITY.md`,
/// "Sizes and ranges", gives the reasons).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limit {
    /// Smallest value.
    pub lo: f64,
    /// Largest value.
    pub hi: f64,
    /// The unit, for messages.
    pub unit: &'static str,
}

/// The documented ranges of the object and set files' fields, and the other bounds the files are
/// checked against (`docs/RELIABILITY.md`, "Sizes and ranges", gives the reasons).
pub mod limits {
    use super::Limit;

    const fn limit(lo: f64, hi: f64, unit: &'static str) -> Limit {
        Limit { lo, hi, unit }
    }

    /// Radii (and neck radii) of round objects, m: from 5 mm (a pen) to 60 mm, half the open
    /// fingers' 122 mm span.
    pub const RADIUS: Limit = limit(0.005, 0.06, "m");
    /// Heights of cylinders and bottles, m.
    pub const HEIGHT: Limit = limit(0.01, 0.5, "m");
    /// Box edges, m.
    pub const BOX_EDGE: Limit = limit(0.01, 0.5, "m");
    /// Object mass, kg (the Mico lifts about 2 kg; heavier objects stand for immovable ones).
    pub const MASS: Limit = limit(1e-3, 10.0, "kg");
    /// Coulomb coefficients.
    pub const FRICTION: Limit = limit(0.0, 2.0, "");
    /// Height of the hand axis above the table for a horizontal approach, m.
    pub const HAND_HEIGHT: Limit = limit(0.01, 0.5, "m");
    /// Palm-to-object start gap, m: at least [`MIN_START_GAP`] (the controller's tare ends within
    /// 5 mm of travel, `tg_controller::limits::MAX_TARE_TRAVEL`), at most 20 cm (36 s at 5.5 mm/s).
    pub const GAP: Limit = limit(MIN_START_GAP, 0.2, "m");
    /// Lateral and vertical start offsets, m: within the open fingers' half span.
    pub const OFFSET: Limit = limit(-0.06, 0.06, "m");
    /// Object yaw and placement heading, rad.
    pub const YAW: Limit = limit(-std::f64::consts::PI, std::f64::consts::PI, "rad");
    /// Approach misalignment, rad (about 29 degrees; the files use up to 0.3).
    pub const APPROACH_YAW: Limit = limit(-0.5, 0.5, "rad");
    /// Placement coordinates, m.
    pub const PLACEMENT: Limit = limit(-0.7, 0.7, "m");
    /// Gap between the object and its backstop, m.
    pub const BACKSTOP_GAP: Limit = limit(0.0, 0.1, "m");
    /// The smallest palm-to-object start gap, m; equal to `tg_controller::limits::MIN_START_GAP`.
    pub const MIN_START_GAP: f64 = 0.01;
    /// Largest horizontal distance of an object from the base axis, m (the Mico's reach).
    pub const MAX_PLACEMENT_REACH: f64 = 0.7;
    /// Most episodes of one set entry.
    pub const MAX_SET_COUNT: usize = 10_000;
    /// Most entries of a set file.
    pub const MAX_SET_ENTRIES: usize = 1_000;
}

/// One object scene, as loaded and validated from a TOML file.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectSpec {
    /// Scene name (unique within a set).
    pub name: String,
    /// Free text: what the case shows.
    pub description: String,
    /// The file it came from (or the label given to [`ObjectSpec::from_toml_str`]).
    pub source: String,
    /// Attainable or hard.
    pub category: Category,
    /// Shape and size.
    pub shape: ObjectShape,
    /// Mass, kg.
    pub mass: f64,
    /// Pair friction coefficients.
    pub friction: Friction,
    /// Start-pose distribution.
    pub approach: Approach,
    /// Nominal object position.
    pub placement: Placement,
    /// Optional backstop wall.
    pub backstop: Option<Backstop>,
}

/// One start pose drawn from an [`Approach`] (see there for the meaning of each field).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartSample {
    /// Palm-to-object gap, m.
    pub gap: f64,
    /// Lateral offset along the closing direction, m.
    pub lateral: f64,
    /// Offset along hand y, m.
    pub vertical: f64,
    /// Object yaw, rad.
    pub yaw: f64,
    /// Approach misalignment, rad.
    pub approach_yaw: f64,
}

/// The values an object file may leave out.
pub mod defaults {
    use super::Placement;

    /// The wall height when an object file gives none, m.
    pub const BACKSTOP_HEIGHT: f64 = 0.2;

    /// Default placement of objects: 0.45 m from the base axis, 45 degrees to its right, approached
    /// along base +x. Straight in front (radial approach) the Mico cannot hold the hand horizontal
    /// at table height within 0.35-0.45 m (joint 2 and 3 limits); this placement has a
    /// well-conditioned start with the wrist clear of the table (see `docs/SIMULATION.md`).
    pub const PLACEMENT: Placement = Placement {
        x: 0.32,
        y: -0.32,
        heading: 0.0,
    };
}

impl ObjectSpec {
    /// Loads and validates an object file.
    ///
    /// # Errors
    /// [`SimError::InputFile`], [`SimError::Toml`], and a [`SimError::MissingField`],
    /// [`SimError::InvalidField`] or [`SimError::UnknownField`] naming the file and the field.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, SimError> {
        let path = path.as_ref();
        let text = read_scene_file(path)?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates object TOML; `source` names it in errors.
    ///
    /// # Errors
    /// As [`ObjectSpec::from_file`], without the I/O.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Self, SimError> {
        let table = parse(text, source)?;
        let mut root = Fields::new(&table, "", source);
        let name = root.string("name")?;
        let description = root.opt_string("description")?.unwrap_or_default();
        let category = match root.string("category")?.as_str() {
            "attainable" => Category::Attainable,
            "hard" => Category::Hard,
            other => {
                return Err(root.invalid(
                    "category",
                    format!("unknown category '{other}' (expected 'attainable' or 'hard')"),
                ))
            }
        };
        let (shape, mass) = parse_object(&mut root)?;
        let friction = parse_friction(&mut root)?;
        let approach = parse_approach(&mut root)?;
        let placement = parse_placement(&mut root)?;
        let backstop = parse_backstop(&mut root)?;
        root.finish()?;
        Ok(ObjectSpec {
            name,
            description,
            source: source.to_string(),
            category,
            shape,
            mass,
            friction,
            approach,
            placement,
            backstop,
        })
    }

    /// Draws the start pose for `seed` (deterministic: a PCG64 stream seeded with `seed`).
    pub fn sample_start(&self, seed: u64) -> StartSample {
        let mut rng = Pcg64::seed_from_u64(seed);
        let a = &self.approach;
        StartSample {
            gap: a.gap.sample(&mut rng),
            lateral: a.lateral.sample(&mut rng),
            vertical: a.vertical.sample(&mut rng),
            yaw: a.yaw.sample(&mut rng),
            approach_yaw: a.approach_yaw.sample(&mut rng),
        }
    }

    /// The nominal start (every range at its midpoint), for tests and plots.
    pub fn nominal_start(&self) -> StartSample {
        let mid = |r: &Range| 0.5 * (r.lo + r.hi);
        let a = &self.approach;
        StartSample {
            gap: mid(&a.gap),
            lateral: mid(&a.lateral),
            vertical: mid(&a.vertical),
            yaw: mid(&a.yaw),
            approach_yaw: mid(&a.approach_yaw),
        }
    }
}

/// The `[object]` table: the shape and the mass.
fn parse_object(root: &mut Fields<'_>) -> Result<(ObjectShape, f64), SimError> {
    let mut obj = root.table("object")?;
    let shape_name = obj.string("shape")?;
    let shape = match shape_name.as_str() {
        "cylinder" => ObjectShape::Cylinder {
            radius: obj.within("radius", RADIUS)?,
            height: obj.within("height", HEIGHT)?,
        },
        "box" => ObjectShape::Box {
            size: obj.positive3("size")?,
        },
        "sphere" => ObjectShape::Sphere {
            radius: obj.within("radius", RADIUS)?,
        },
        "bottle" => parse_bottle(&mut obj)?,
        other => {
            return Err(obj.invalid(
                "shape",
                format!("unknown shape '{other}' (expected cylinder, box, sphere or bottle)"),
            ))
        }
    };
    let mass = obj.within("mass", MASS)?;
    obj.finish()?;
    Ok((shape, mass))
}

/// A bottle's sizes from the `[object]` table, its neck narrower and lower than its body.
fn parse_bottle(obj: &mut Fields<'_>) -> Result<ObjectShape, SimError> {
    let radius = obj.within("radius", RADIUS)?;
    let height = obj.within("height", HEIGHT)?;
    let neck_radius = obj.within("neck_radius", RADIUS)?;
    let neck_height = obj.within("neck_height", HEIGHT)?;
    if neck_radius >= radius {
        return Err(obj.invalid(
            "neck_radius",
            format!("{neck_radius} must be smaller than radius {radius}"),
        ));
    }
    if neck_height >= height {
        return Err(obj.invalid(
            "neck_height",
            format!("{neck_height} must be smaller than height {height}"),
        ));
    }
    Ok(ObjectShape::Bottle {
        radius,
        height,
        neck_radius,
        neck_height,
    })
}

/// The `[friction]` table: the palm defaults to the fingers' value, the backstop to the table's.
fn parse_friction(root: &mut Fields<'_>) -> Result<Friction, SimError> {
    let mut fr = root.table("friction")?;
    let table_mu = fr.within("table", FRICTION)?;
    let hand_mu = fr.within("hand", FRICTION)?;
    let friction = Friction {
        table: table_mu,
        fingers: hand_mu,
        palm: fr.opt_within("palm", FRICTION)?.unwrap_or(hand_mu),
        backstop: fr.opt_within("backstop", FRICTION)?.unwrap_or(table_mu),
    };
    fr.finish()?;
    Ok(friction)
}

/// The `[approach]` table; the offsets it leaves out are fixed at 0.
fn parse_approach(root: &mut Fields<'_>) -> Result<Approach, SimError> {
    let mut ap = root.table("approach")?;
    let direction = match ap.string("direction")?.as_str() {
        "horizontal" => ApproachDirection::Horizontal,
        "above" => ApproachDirection::Above,
        other => {
            return Err(ap.invalid(
                "direction",
                format!("unknown direction '{other}' (expected 'horizontal' or 'above')"),
            ))
        }
    };
    let height = ap.opt_within("height", HAND_HEIGHT)?;
    let gap = ap.range("gap")?;
    ap.range_within("gap", gap, GAP)?;
    let mut offset = |key: &'static str, limit: Limit| -> Result<Range, SimError> {
        let r = ap.opt_range(key)?.unwrap_or(Range::fixed(0.0));
        ap.range_within(key, r, limit)?;
        Ok(r)
    };
    let approach = Approach {
        direction,
        height,
        gap,
        lateral: offset("lateral", OFFSET)?,
        vertical: offset("vertical", OFFSET)?,
        yaw: offset("yaw", YAW)?,
        approach_yaw: offset("approach_yaw", APPROACH_YAW)?,
    };
    ap.finish()?;
    Ok(approach)
}

/// The optional `[placement]` table, within the Mico's reach ([`defaults::PLACEMENT`] without
/// it, and for each value it leaves out).
fn parse_placement(root: &mut Fields<'_>) -> Result<Placement, SimError> {
    let placement = match root.opt_table("placement")? {
        Some(mut pl) => {
            let p = Placement {
                x: pl
                    .opt_within("x", PLACEMENT)?
                    .unwrap_or(defaults::PLACEMENT.x),
                y: pl
                    .opt_within("y", PLACEMENT)?
                    .unwrap_or(defaults::PLACEMENT.y),
                heading: pl
                    .opt_within("heading", YAW)?
                    .unwrap_or(defaults::PLACEMENT.heading),
            };
            let reach = p.x.hypot(p.y);
            if reach > MAX_PLACEMENT_REACH {
                return Err(pl.invalid(
                    "x",
                    format!(
                        "the object at ({}, {}) is {reach:.3} m from the base axis, beyond the Mico's {MAX_PLACEMENT_REACH} m reach",
                        p.x, p.y
                    ),
                ));
            }
            pl.finish()?;
            p
        }
        None => defaults::PLACEMENT,
    };
    Ok(placement)
}

/// The optional `[backstop]` table.
fn parse_backstop(root: &mut Fields<'_>) -> Result<Option<Backstop>, SimError> {
    let backstop = match root.opt_table("backstop")? {
        Some(mut bs) => {
            let gap = bs.within("gap", BACKSTOP_GAP)?;
            let height = match bs.opt_non_negative("height")? {
                None => defaults::BACKSTOP_HEIGHT,
                Some(h) if h > 0.0 && h <= 1.0 => h,
                Some(h) => return Err(bs.invalid("height", format!("{h} m must be in (0, 1]"))),
            };
            let b = Backstop { gap, height };
            bs.finish()?;
            Some(b)
        }
        None => None,
    };
    Ok(backstop)
}

/// One line of an object set: an object scene and how many episodes to run on it.
#[derive(Clone, Debug, PartialEq)]
pub struct SetEntry {
    /// The object scene.
    pub object: ObjectSpec,
    /// Number of episodes.
    pub count: usize,
    /// Seed of the first episode; the others use `seed + 1`, `seed + 2`, ...
    pub first_seed: u64,
}

/// A set of object scenes with episode counts (the bundled `bench`), for benchmarks.
///
/// ```no_run
/// let set = tg_sim::ObjectSet::from_file("crates/sim/data/objects/bench.toml").unwrap();
/// for (object, seed) in set.episodes() {
///     println!("{} seed {seed}", object.name);
/// }
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectSet {
    /// Set name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// The entries, in file order.
    pub entries: Vec<SetEntry>,
}

impl ObjectSet {
    /// Loads a set file; object paths in it are relative to the set file's directory.
    ///
    /// # Errors
    /// Every error of [`ObjectSpec::from_file`] for each listed object, and field errors in the
    /// set file itself (missing `object`, zero `count`, duplicate names).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, SimError> {
        let path = path.as_ref();
        let text = read_scene_file(path)?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::parse_with(&text, &path.display().to_string(), |object| {
            ObjectSpec::from_file(dir.join(object))
        })
    }

    /// Parses set TOML named `source` in errors; `load` turns each entry's `object` value
    /// (a file name relative to the set) into its scene: from disk for a set file, from the
    /// bundled files for a bundled set.
    pub(crate) fn parse_with(
        text: &str,
        source: &str,
        mut load: impl FnMut(&str) -> Result<ObjectSpec, SimError>,
    ) -> Result<Self, SimError> {
        let source = source.to_string();
        let table = parse(text, &source)?;
        let mut root = Fields::new(&table, "", &source);
        let name = root.string("name")?;
        let description = root.opt_string("description")?.unwrap_or_default();
        let list = root.array_of_tables("entry")?;
        let mut entries: Vec<SetEntry> = Vec::with_capacity(list.len());
        if list.len() > MAX_SET_ENTRIES {
            return Err(root.invalid(
                "entry",
                format!(
                    "{} entries, at most {MAX_SET_ENTRIES} are allowed",
                    list.len()
                ),
            ));
        }
        for mut e in list {
            let file = e.string("object")?;
            let count = e.integer("count")?;
            if !(1..=MAX_SET_COUNT as i64).contains(&count) {
                return Err(e.invalid("count", format!("{count} must be in 1..={MAX_SET_COUNT}")));
            }
            let first_seed = e.opt_integer("seed")?.unwrap_or(0);
            if first_seed < 0 {
                return Err(e.invalid("seed", format!("{first_seed} must be >= 0")));
            }
            e.finish()?;
            let object = load(&file)?;
            if entries.iter().any(|x| x.object.name == object.name) {
                return Err(SimError::InvalidField {
                    file: source.clone(),
                    field: format!("{}.object", e.prefix),
                    message: format!("object name '{}' appears twice", object.name),
                });
            }
            entries.push(SetEntry {
                object,
                count: count as usize,
                first_seed: first_seed as u64,
            });
        }
        root.finish()?;
        Ok(ObjectSet {
            name,
            description,
            entries,
        })
    }

    /// Every (object, seed) episode of the set, in file order.
    pub fn episodes(&self) -> Vec<(&ObjectSpec, u64)> {
        self.entries
            .iter()
            .flat_map(|e| (0..e.count as u64).map(move |i| (&e.object, e.first_seed + i)))
            .collect()
    }
}

/// Reads an object or object-set file within [`tg_input::limits::MAX_CONFIG_BYTES`].
pub fn read_scene_file(path: &Path) -> Result<String, SimError> {
    Ok(tg_input::read_text(
        path,
        tg_input::limits::MAX_CONFIG_BYTES,
        "object file",
    )?)
}

fn parse(text: &str, source: &str) -> Result<Table, SimError> {
    toml::from_str::<Table>(text).map_err(|e| SimError::Toml {
        file: source.to_string(),
        message: e.to_string(),
    })
}

/// A typed view of one TOML table that remembers which keys were read, so that unknown keys
/// (typos) are reported instead of silently ignored.
struct Fields<'a> {
    table: &'a Table,
    prefix: String,
    file: &'a str,
    used: Vec<&'static str>,
}

impl<'a> Fields<'a> {
    fn new(table: &'a Table, prefix: &str, file: &'a str) -> Self {
        Fields {
            table,
            prefix: prefix.to_string(),
            file,
            used: Vec::new(),
        }
    }

    fn path(&self, key: &str) -> String {
        if self.prefix.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.prefix)
        }
    }

    fn invalid(&self, key: &str, message: String) -> SimError {
        SimError::InvalidField {
            file: self.file.to_string(),
            field: self.path(key),
            message,
        }
    }

    fn get(&mut self, key: &'static str) -> Option<&'a Value> {
        self.used.push(key);
        self.table.get(key)
    }

    fn require(&mut self, key: &'static str) -> Result<&'a Value, SimError> {
        self.get(key).ok_or_else(|| SimError::MissingField {
            file: self.file.to_string(),
            field: self.path(key),
        })
    }

    fn type_error(&self, key: &str, expected: &str, v: &Value) -> SimError {
        self.invalid(
            key,
            format!("expected {expected}, found {} `{v}`", v.type_str()),
        )
    }

    fn string(&mut self, key: &'static str) -> Result<String, SimError> {
        let v = self.require(key)?;
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| self.type_error(key, "a string", v))
    }

    fn opt_string(&mut self, key: &'static str) -> Result<Option<String>, SimError> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => v
                .as_str()
                .map(|s| Some(s.to_string()))
                .ok_or_else(|| self.type_error(key, "a string", v)),
        }
    }

    fn number(&self, key: &str, v: &Value) -> Result<f64, SimError> {
        let x = match v {
            Value::Float(f) => *f,
            Value::Integer(i) => *i as f64,
            other => return Err(self.type_error(key, "a number", other)),
        };
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.invalid(key, format!("{x} is not finite")))
        }
    }

    fn f64(&mut self, key: &'static str) -> Result<f64, SimError> {
        let v = self.require(key)?;
        self.number(key, v)
    }

    fn opt_f64(&mut self, key: &'static str) -> Result<Option<f64>, SimError> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => self.number(key, v).map(Some),
        }
    }

    fn check_non_negative(&self, key: &str, x: f64) -> Result<f64, SimError> {
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(self.invalid(key, format!("{x} must be >= 0")))
        }
    }

    fn check_within(&self, key: &str, x: f64, limit: Limit) -> Result<f64, SimError> {
        if x >= limit.lo && x <= limit.hi {
            Ok(x)
        } else {
            Err(self.invalid(
                key,
                format!("{x} must be in [{}, {}] {}", limit.lo, limit.hi, limit.unit),
            ))
        }
    }

    fn within(&mut self, key: &'static str, limit: Limit) -> Result<f64, SimError> {
        let x = self.f64(key)?;
        self.check_within(key, x, limit)
    }

    fn opt_within(&mut self, key: &'static str, limit: Limit) -> Result<Option<f64>, SimError> {
        match self.opt_f64(key)? {
            None => Ok(None),
            Some(x) => self.check_within(key, x, limit).map(Some),
        }
    }

    fn range_within(&self, key: &str, r: Range, limit: Limit) -> Result<(), SimError> {
        if r.lo >= limit.lo && r.hi <= limit.hi {
            Ok(())
        } else {
            Err(self.invalid(
                key,
                format!(
                    "[{}, {}] must lie within [{}, {}] {}",
                    r.lo, r.hi, limit.lo, limit.hi, limit.unit
                ),
            ))
        }
    }

    fn opt_non_negative(&mut self, key: &'static str) -> Result<Option<f64>, SimError> {
        match self.opt_f64(key)? {
            None => Ok(None),
            Some(x) => self.check_non_negative(key, x).map(Some),
        }
    }

    fn integer(&mut self, key: &'static str) -> Result<i64, SimError> {
        let v = self.require(key)?;
        v.as_integer()
            .ok_or_else(|| self.type_error(key, "an integer", v))
    }

    fn opt_integer(&mut self, key: &'static str) -> Result<Option<i64>, SimError> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => v
                .as_integer()
                .map(Some)
                .ok_or_else(|| self.type_error(key, "an integer", v)),
        }
    }

    fn positive3(&mut self, key: &'static str) -> Result<[f64; 3], SimError> {
        let v = self.require(key)?;
        let arr = v
            .as_array()
            .filter(|a| a.len() == 3)
            .ok_or_else(|| self.type_error(key, "an array of 3 numbers", v))?;
        let mut out = [0.0; 3];
        for (o, x) in out.iter_mut().zip(arr) {
            *o = self.check_within(key, self.number(key, x)?, BOX_EDGE)?;
        }
        Ok(out)
    }

    fn to_range(&self, key: &str, v: &Value) -> Result<Range, SimError> {
        let r = match v {
            Value::Array(a) if a.len() == 2 => Range {
                lo: self.number(key, &a[0])?,
                hi: self.number(key, &a[1])?,
            },
            Value::Float(_) | Value::Integer(_) => Range::fixed(self.number(key, v)?),
            other => return Err(self.type_error(key, "a number or [lo, hi]", other)),
        };
        if r.lo > r.hi {
            return Err(self.invalid(key, format!("lower bound {} > upper bound {}", r.lo, r.hi)));
        }
        Ok(r)
    }

    fn range(&mut self, key: &'static str) -> Result<Range, SimError> {
        let v = self.require(key)?;
        self.to_range(key, v)
    }

    fn opt_range(&mut self, key: &'static str) -> Result<Option<Range>, SimError> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => self.to_range(key, v).map(Some),
        }
    }

    fn table(&mut self, key: &'static str) -> Result<Fields<'a>, SimError> {
        let v = self.require(key)?;
        match v.as_table() {
            Some(t) => Ok(Fields::new(t, &self.path(key), self.file)),
            None => Err(self.type_error(key, "a table", v)),
        }
    }

    fn opt_table(&mut self, key: &'static str) -> Result<Option<Fields<'a>>, SimError> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => match v.as_table() {
                Some(t) => Ok(Some(Fields::new(t, &self.path(key), self.file))),
                None => Err(self.type_error(key, "a table", v)),
            },
        }
    }

    fn array_of_tables(&mut self, key: &'static str) -> Result<Vec<Fields<'a>>, SimError> {
        let v = self.require(key)?;
        let arr = v
            .as_array()
            .filter(|a| !a.is_empty())
            .ok_or_else(|| self.type_error(key, "a non-empty array of tables ([[entry]])", v))?;
        arr.iter()
            .enumerate()
            .map(|(i, item)| match item.as_table() {
                Some(t) => Ok(Fields::new(
                    t,
                    &format!("{}[{i}]", self.path(key)),
                    self.file,
                )),
                None => Err(self.type_error(key, "a table", item)),
            })
            .collect()
    }

    /// Fails on the first key that was never read.
    fn finish(&self) -> Result<(), SimError> {
        for key in self.table.keys() {
            if !self.used.contains(&key.as_str()) {
                return Err(SimError::UnknownField {
                    file: self.file.to_string(),
                    field: self.path(key),
                    allowed: self.used.join(", "),
                });
            }
        }
        Ok(())
    }
}
