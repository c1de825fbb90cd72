//! (skeleton)
#![deny(missing_docs)]
