//! Positional command-line numbers of the examples.

/// The `i`-th command-line argument as a `u64`, `default` when it is absent or not a number.
pub fn arg_u64(i: usize, default: u64) -> u64 {
    std::env::args()
        .nth(i)
        .and_then(|a| a.parse().ok())
        .unwrap_or(default)
}
