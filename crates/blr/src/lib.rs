//! fastslow-blr (work in progress).
