//! Kernel errors: small `Copy` values that say what went wrong and where.
//!
//! The kernel never panics on input; every check that can fail on user data returns one
//! of these. The harness turns them into a message and a non-zero exit.

use core::fmt;

/// Everything the kernel can refuse or fail on.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Error {
    /// A caller-provided buffer is too small for the requested size.
    StorageTooSmall {
        /// Which buffer.
        what: &'static str,
        /// Elements needed.
        needed: usize,
        /// Elements provided.
        got: usize,
    },
    /// A fixed-capacity container is full.
    CapacityExceeded {
        /// Which container.
        what: &'static str,
        /// Its capacity.
        capacity: usize,
    },
    /// A value that must be finite is NaN or infinite.
    NonFinite {
        /// Which quantity.
        what: &'static str,
        /// Index of the node, element or particle that holds it.
        index: usize,
    },
    /// A parameter is outside its admissible range.
    BadParameter {
        /// Which parameter.
        what: &'static str,
        /// What was expected.
        expected: &'static str,
    },
    /// The mesh is malformed.
    BadMesh {
        /// What is wrong.
        what: &'static str,
        /// The element (or node, or edge) index it concerns.
        index: usize,
    },
    /// The solution became non-finite or the time step collapsed.
    Unstable {
        /// What diverged.
        what: &'static str,
        /// Node, element or particle index.
        index: usize,
        /// Simulated time at which it was detected, s.
        t: f64,
    },
    /// A particle has more simultaneous contacts than its contact list holds.
    TooManyContacts {
        /// The particle's index.
        particle: usize,
        /// Capacity of its contact list.
        capacity: usize,
    },
    /// A particle's data are invalid (what is wrong, and which particle).
    BadParticle {
        /// What is wrong.
        what: &'static str,
        /// The particle's index.
        particle: usize,
    },
    /// A binary scene image is corrupt or of an unknown version.
    BadImage {
        /// What is wrong.
        what: &'static str,
        /// Byte offset.
        offset: usize,
    },
    /// A state snapshot ([`crate::snapshot`]) is short, too long or holds a value outside
    /// its field's range.
    BadSnapshot {
        /// The field that is wrong.
        what: &'static str,
        /// Byte offset in the snapshot.
        offset: usize,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::StorageTooSmall { what, needed, got } => {
                write!(f, "storage for {what} too small: need {needed}, got {got}")
            }
            Error::CapacityExceeded { what, capacity } => {
                write!(f, "capacity of {what} ({capacity}) exceeded")
            }
            Error::NonFinite { what, index } => write!(f, "{what} at index {index} is not finite"),
            Error::BadParameter { what, expected } => {
                write!(f, "parameter {what}: expected {expected}")
            }
            Error::BadMesh { what, index } => write!(f, "bad mesh: {what} (index {index})"),
            Error::Unstable { what, index, t } => {
                write!(f, "unstable: {what} at index {index}, t = {t} s")
            }
            Error::TooManyContacts { particle, capacity } => write!(
                f,
                "particle {particle} has more than {capacity} simultaneous contacts"
            ),
            Error::BadParticle { what, particle } => write!(f, "particle {particle}: {what}"),
            Error::BadImage { what, offset } => {
                write!(f, "bad scene image: {what} at byte {offset}")
            }
            Error::BadSnapshot { what, offset } => {
                write!(f, "bad state snapshot: {what} at byte {offset}")
            }
        }
    }
}

/// Kernel result type.
pub type Result<T> = core::result::Result<T, Error>;
