//! fastslow-mpc (work in progress).
