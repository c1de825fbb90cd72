//! Integration tests of the `kfm` binary: one test binary, a temp-dir helper,
//! the real executable run as a user would.

mod util;

mod baselines;
mod batch;
mod blender;
mod classify;
mod crossmodel;
mod distance;
mod distortion;
mod edit;
mod eval;
mod fit;
mod formats;
mod glb_layout;
mod inputs;
mod pipes;
mod readme;
mod reliability;
mod template;
mod track;
mod usage;
mod verdict;
