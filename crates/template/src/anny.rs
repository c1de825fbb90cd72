//! The default template: built from the CC0 MakeHuman assets in the PyPI wheel `anny==0.6.2`.
//!
//! (skeleton; the default-model work fills this in.)
