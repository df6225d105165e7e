//! Status codes returned by every fallible function of the C ABI.

use reflex_core::CoreError;

/// The outcome of a call. `REFLEX_STATUS_OK` is 0; values are never reused for another
/// meaning. On anything but OK, `reflex_last_error` gives the message for this thread.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum reflex_status {
    /// Success.
    Ok = 0,
    /// A required pointer argument was NULL.
    NullPointer = 1,
    /// An argument has an invalid value (NaN, negative, out of range, contradictory).
    InvalidArgument = 2,
    /// A buffer or vector has the wrong number of elements.
    WrongLength = 3,
    /// A string argument is not valid UTF-8.
    InvalidUtf8 = 4,
    /// A file could not be read.
    Io = 5,
    /// The robot model (URDF, meshes, SRDF) is invalid or incomplete.
    Model = 6,
    /// No camera has this id.
    UnknownCamera = 7,
    /// The camera has no static baseline yet: capture one first.
    NoBaseline = 8,
    /// No collision-free path was found within the budget.
    PlanningFailed = 9,
    /// A scenario file is invalid.
    Scenario = 10,
    /// An index is out of range (a link index, a waypoint index).
    OutOfRange = 11,
    /// A panic was caught inside Reflex; the object it happened in is now unusable.
    Panic = 12,
    /// The object panicked in an earlier call and refuses further calls: free it.
    Poisoned = 13,
    /// Any other failure inside the engine.
    Internal = 14,
    /// A timestamp out of order: a joint state or a camera's frame older than the last one, a
    /// frame stamped after its arrival or arriving before the last tick, a tick not after the
    /// last.
    OutOfOrder = 15,
}

impl reflex_status {
    /// The C name of the status, for logs.
    pub fn name(self) -> &'static str {
        match self {
            reflex_status::Ok => "REFLEX_STATUS_OK",
            reflex_status::NullPointer => "REFLEX_STATUS_NULL_POINTER",
            reflex_status::InvalidArgument => "REFLEX_STATUS_INVALID_ARGUMENT",
            reflex_status::WrongLength => "REFLEX_STATUS_WRONG_LENGTH",
            reflex_status::InvalidUtf8 => "REFLEX_STATUS_INVALID_UTF8",
            reflex_status::Io => "REFLEX_STATUS_IO",
            reflex_status::Model => "REFLEX_STATUS_MODEL",
            reflex_status::UnknownCamera => "REFLEX_STATUS_UNKNOWN_CAMERA",
            reflex_status::NoBaseline => "REFLEX_STATUS_NO_BASELINE",
            reflex_status::PlanningFailed => "REFLEX_STATUS_PLANNING_FAILED",
            reflex_status::Scenario => "REFLEX_STATUS_SCENARIO",
            reflex_status::OutOfRange => "REFLEX_STATUS_OUT_OF_RANGE",
            reflex_status::Panic => "REFLEX_STATUS_PANIC",
            reflex_status::Poisoned => "REFLEX_STATUS_POISONED",
            reflex_status::Internal => "REFLEX_STATUS_INTERNAL",
            reflex_status::OutOfOrder => "REFLEX_STATUS_OUT_OF_ORDER",
        }
    }
}

/// An error on its way out through the ABI: a status and a message.
#[derive(Debug)]
pub struct FfiError {
    pub status: reflex_status,
    pub message: String,
}

impl FfiError {
    pub fn new(status: reflex_status, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
        }
    }
}

impl From<CoreError> for FfiError {
    fn from(e: CoreError) -> Self {
        let status = match &e {
            CoreError::Io { .. } => reflex_status::Io,
            CoreError::UrdfParse { .. }
            | CoreError::UrdfModel { .. }
            | CoreError::Srdf { .. }
            | CoreError::MeshNotFound { .. }
            | CoreError::Mesh { .. } => reflex_status::Model,
            CoreError::WrongLength { .. } => reflex_status::WrongLength,
            _ => reflex_status::InvalidArgument,
        };
        FfiError::new(status, e.to_string())
    }
}
