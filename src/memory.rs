//! How much memory this process may use, for the stages' estimates before they allocate
//! (the simulation's particle budget, the surface stage's sparse grid).

/// Memory this process may use (bytes): `RANKINE_MAX_MEMORY_MB` when set; otherwise the smaller
/// of the machine's available memory (`MemAvailable` in /proc/meminfo) and the cgroup limit
/// (cgroup v2 `memory.max`, as Slurm and containers set it). `None` where none can be read.
/// Read by hand: two small text files, where the `sysinfo` crate would add a system-wide
/// dependency for one number.
pub fn available() -> Option<f64> {
    if let Some(mb) = std::env::var("RANKINE_MAX_MEMORY_MB")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
    {
        return Some(mb * 1.0e6);
    }
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find_map(|l| l.strip_prefix("MemAvailable:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
            .map(|kb| kb * 1024.0)
    });
    let cgroup = std::fs::read_to_string("/sys/fs/cgroup/memory.max")
        .ok()
        .and_then(|t| t.trim().parse::<f64>().ok());
    [meminfo, cgroup].into_iter().flatten().reduce(f64::min)
}
