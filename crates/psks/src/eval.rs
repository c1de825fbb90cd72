//! (eval: in progress)
