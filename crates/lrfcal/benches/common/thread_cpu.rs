//! A criterion measurement of the calling thread's CPU time (Linux `/proc/thread-self/schedstat`,
//! nanoseconds), so benchmark figures mean "one core" even when the machine is shared and wall
//! clock is inflated by other load. Falls back to wall clock where the file is absent.

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::Throughput;
use std::time::Instant;

/// Thread CPU time in nanoseconds.
pub struct ThreadCpu;

fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// Start point: CPU ns when available, else wall clock.
pub enum Start {
    Cpu(u64),
    Wall(Instant),
}

impl Measurement for ThreadCpu {
    type Intermediate = Start;
    type Value = f64;

    fn start(&self) -> Start {
        match thread_cpu_ns() {
            Some(t) => Start::Cpu(t),
            None => Start::Wall(Instant::now()),
        }
    }

    fn end(&self, i: Start) -> f64 {
        match i {
            Start::Cpu(t0) => thread_cpu_ns().map_or(0.0, |t| t.saturating_sub(t0) as f64),
            Start::Wall(t0) => t0.elapsed().as_nanos() as f64,
        }
    }

    fn add(&self, a: &f64, b: &f64) -> f64 {
        a + b
    }

    fn zero(&self) -> f64 {
        0.0
    }

    fn to_f64(&self, v: &f64) -> f64 {
        *v
    }

    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuFormatter
    }
}

struct CpuFormatter;

impl CpuFormatter {
    fn unit(typical_ns: f64) -> (f64, &'static str) {
        if typical_ns < 1e3 {
            (1.0, "ns cpu")
        } else if typical_ns < 1e6 {
            (1e3, "µs cpu")
        } else if typical_ns < 1e9 {
            (1e6, "ms cpu")
        } else {
            (1e9, "s cpu")
        }
    }
}

impl ValueFormatter for CpuFormatter {
    fn scale_values(&self, typical: f64, values: &mut [f64]) -> &'static str {
        let (d, u) = Self::unit(typical);
        values.iter_mut().for_each(|v| *v /= d);
        u
    }

    fn scale_throughputs(&self, _typical: f64, t: &Throughput, values: &mut [f64]) -> &'static str {
        let n = match t {
            Throughput::Bytes(n) | Throughput::BytesDecimal(n) | Throughput::Elements(n) => *n,
            _ => 1,
        } as f64;
        values.iter_mut().for_each(|v| *v = n * 1e9 / *v);
        "per cpu-s"
    }

    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}
