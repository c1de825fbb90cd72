//! kfm: a 3D face from the 68 facial landmarks of one photo.
#![deny(missing_docs)]

pub use dlm;
pub use kendall_core;
pub use psks;
pub use regen;
pub use template;
