//! CPU time of this process, for the speed figures of examples and studies: on a shared machine
//! wall clock is inflated by other load, CPU time is not.

/// User + system CPU seconds of this process (Linux `/proc/self/stat`, 10 ms resolution);
/// `0.0` where that file is not available.
pub fn process_cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // fields after the command name (which may contain spaces) closed by ')'
    let f: Vec<&str> = s
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let tick = 100.0; // USER_HZ
    let u: f64 = f.get(11).and_then(|x| x.parse().ok()).unwrap_or(0.0);
    let k: f64 = f.get(12).and_then(|x| x.parse().ok()).unwrap_or(0.0);
    (u + k) / tick
}

#[cfg(test)]
mod tests {
    #[test]
    fn grows_with_work() {
        if !std::path::Path::new("/proc/self/stat").exists() {
            eprintln!("skipped: no /proc/self/stat on this system");
            return;
        }
        let c0 = super::process_cpu_seconds();
        let mut x = 0.0f64;
        let mut i = 0u64;
        // spin until the 10 ms tick moves (bounded), so the reading is known to advance
        while super::process_cpu_seconds() <= c0 && i < 2_000_000_000 {
            x += (i as f64).sqrt();
            i += 1;
        }
        std::hint::black_box(x);
        assert!(super::process_cpu_seconds() > c0);
    }
}
