//! Reflex between processes and machines, over Zenoh: documented, versioned encodings
//! ([`wire`]), key expressions ([`keys`]), sessions ([`net`]), the engine as a node
//! ([`engine`], [`node::serve`]), and recordings that replay bit for bit ([`record`]).
//!
//! The core and the application crates know nothing of it: the engine node drives the same
//! [`reflex_app::Controller`] a host links, through the same calls.

pub mod engine;
pub mod error;
pub mod keys;
pub mod net;
pub mod node;
pub mod record;
pub mod stats;
pub mod wire;

pub use engine::{Call, Clock, Engine, TickOutput};
pub use error::{Result, TransportError};
pub use keys::Keys;
pub use net::NetConfig;
