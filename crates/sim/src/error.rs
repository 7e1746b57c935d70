//! The one error type of the simulation crate.

/// Everything that can go wrong when loading a scene or driving the simulation.
///
/// Each variant names its culprit (file and field, joint, argument) so that a caller can print
/// it as is. Nothing in this crate panics on bad input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// An object or object-set file could not be read: missing, not a regular file, over
    /// [`tg_input::limits::MAX_CONFIG_BYTES`], or not UTF-8.
    #[error(transparent)]
    InputFile(#[from] tg_input::InputFileError),
    /// A file is not valid TOML.
    #[error("{file}: not valid TOML: {message}")]
    Toml {
        /// The file (or `<string>` for text).
        file: String,
        /// What the parser said, with the line.
        message: String,
    },
    /// A required field is absent.
    #[error("{file}: missing field `{field}`")]
    MissingField {
        /// The file.
        file: String,
        /// Dotted path of the field, e.g. `object.mass`.
        field: String,
    },
    /// A field has the wrong type, an out-of-range value or an unknown name.
    #[error("{file}: field `{field}`: {message}")]
    InvalidField {
        /// The file.
        file: String,
        /// Dotted path of the field, e.g. `object.radius`.
        field: String,
        /// What is wrong, with the value found.
        message: String,
    },
    /// A key that the format does not define (usually a typo).
    #[error("{file}: unknown field `{field}` (allowed here: {allowed})")]
    UnknownField {
        /// The file.
        file: String,
        /// Dotted path of the key.
        field: String,
        /// The keys allowed in that table.
        allowed: String,
    },
    /// [`ObjectSpec::bundled`](crate::ObjectSpec::bundled) or
    /// [`ObjectSet::bundled`](crate::ObjectSet::bundled) with a name that is not bundled.
    #[error(
        "unknown bundled {what} '{name}' (bundled: {available}; or give the path of a TOML file)"
    )]
    UnknownBundled {
        /// `object` or `object set`.
        what: &'static str,
        /// The name asked for.
        name: String,
        /// The bundled names, comma separated.
        available: String,
    },
    /// A simulation setting out of its range.
    #[error("invalid simulation setting `{setting}`: {message}")]
    InvalidConfig {
        /// The setting.
        setting: &'static str,
        /// What is wrong.
        message: String,
    },
    /// No joint configuration puts the hand at the scene's start pose.
    #[error("scene '{scene}': no start configuration: {message}")]
    Unreachable {
        /// The object scene.
        scene: String,
        /// Why (IK error, joint limit, reach).
        message: String,
    },
    /// The start pose puts the arm inside the object, the table or a fixture (or the object
    /// inside a fixture), found before the first tick: the first physics step would push the
    /// bodies apart with an arbitrarily large force.
    #[error("{file}: scene '{scene}' (seed {seed}) starts in contact: {contacts}; change the object's size, approach or placement")]
    StartInContact {
        /// The object file.
        file: String,
        /// The scene name.
        scene: String,
        /// The reset seed.
        seed: u64,
        /// The pairs of bodies that overlap, with their depth, e.g.
        /// `m1n6s200_link_finger_tip_1 / backstop (4.2 mm)`.
        contacts: String,
    },
    /// A command holding NaN or an infinity.
    #[error("command field `{field}` holds a non-finite value")]
    NonFiniteCommand {
        /// The field (`joint_velocity[i]` or `finger`).
        field: String,
    },
    /// A command whose joint velocities are not one per arm joint.
    #[error("command has {len} joint velocities, the Mico arm has 6 joints")]
    CommandLength {
        /// The command's length.
        len: usize,
    },
    /// The robot model could not be built.
    #[error("robot model: {0}")]
    Kinematics(#[from] tg_kinematics::KinematicsError),
    /// A long run was asked to stop ([`crate::collect_free_motion_until`]).
    #[error("cancelled after {after_s:.1} s of the {of_s:.1} s collection")]
    Cancelled {
        /// Simulated time reached, s.
        after_s: f64,
        /// Simulated time planned, s.
        of_s: f64,
    },
}
