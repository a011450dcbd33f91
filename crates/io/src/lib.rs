//! fastslow-io (work in progress).
