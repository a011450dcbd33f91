//! fastslow-sim (work in progress).
