//! Memory: how much this process may still allocate, the guard every count from the
//! user or a file passes before it sizes an allocation, the prefetch hint of the hot
//! loops, and the allocator setting that keeps freed memory for the next rebuild. The
//! hint and the setting change how fast memory is reached, never what a structure
//! holds or a trace returns; they are the only `unsafe` code besides the sphere
//! screen's AVX-512 kernel (`simd`) and the optional Embree binding (`embree`, behind
//! the cargo feature of that name); the crate denies it everywhere else.

/// Asks the CPU to start loading the cache line holding `x`, without waiting for it:
/// the traversals call it for the node or cell they visit next, so that its cache miss
/// overlaps the current leaf's tests. A hint only; it does nothing on targets other
/// than x86-64 with SSE.
#[inline(always)]
#[allow(unsafe_code)]
pub fn prefetch<T>(x: &T) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
    // SAFETY: PREFETCHT0 only hints the cache; it never faults, reads no value into
    // the program and writes nothing, so it is sound for any pointer. SSE, which it
    // needs, is part of the x86-64 baseline.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>());
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse")))]
    let _ = x;
}

/// Freed blocks up to this size stay in the allocator's heap instead of going back to
/// the kernel, and reach the next allocation without a page fault.
pub const RETAINED_BLOCK_MAX: usize = 32 << 20;
/// Free memory at the top of a heap is kept up to this much.
pub const RETAINED_TOP_MAX: usize = 256 << 20;

/// Has glibc's allocator keep freed memory for reuse: blocks up to
/// [`RETAINED_BLOCK_MAX`] come from its heaps rather than from fresh `mmap`s, and up to
/// [`RETAINED_TOP_MAX`] of free memory at a heap's top stays mapped. A rebuild frees a
/// structure's megabytes and allocates as many again; on the project's VM each fresh
/// page costs a fault, and this halves the grid's live update at 10⁵ spheres
/// (docs/PERFORMANCE.md). The binaries call it first thing. The process may then hold
/// that much more memory than it uses, which [`available_bytes`] counts as taken.
/// Returns whether both settings were accepted; it does nothing (and returns false)
/// where the C library is not glibc.
#[allow(unsafe_code)]
pub fn retain_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        let (block, top) = (
            RETAINED_BLOCK_MAX as libc::c_int,
            RETAINED_TOP_MAX as libc::c_int,
        );
        // SAFETY: mallopt takes no pointer and only changes two of the allocator's
        // thresholds, under the allocator's own lock (so from any thread); both
        // values are within glibc's accepted range (the mmap threshold at most 32 MiB
        // on 64-bit).
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, block) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, top) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    false
}

/// Used when nothing about the machine's memory can be read (not Linux, or a sandbox
/// without /proc).
const FALLBACK_AVAILABLE_BYTES: u64 = 8 << 30;

/// Bytes this process may still allocate: the least of the machine's `MemAvailable`,
/// the address-space limit (`ulimit -v`) less what the process already maps, and its
/// cgroup's memory limit less the cgroup's usage (v2 `memory.max`, or v1
/// `memory.limit_in_bytes`). 8 GiB when none of them can be read.
pub fn available_bytes() -> u64 {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    let machine = read("/proc/meminfo").and_then(|t| meminfo_kib(&t, "MemAvailable:"));
    let address_space = read("/proc/self/limits")
        .and_then(|t| address_space_limit(&t))
        .map(|limit| {
            let mapped = read("/proc/self/status")
                .and_then(|t| meminfo_kib(&t, "VmSize:"))
                .unwrap_or(0);
            limit.saturating_sub(mapped)
        });
    let cgroup = read("/proc/self/cgroup").and_then(|t| cgroup_room(&t, read));
    [machine, address_space, cgroup]
        .into_iter()
        .flatten()
        .min()
        .unwrap_or(FALLBACK_AVAILABLE_BYTES)
}

/// `NAME  123456 kB` in a /proc file (`/proc/meminfo`, `/proc/self/status`) → bytes.
fn meminfo_kib(text: &str, name: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with(name))?;
    let mut words = line[name.len()..].split_whitespace();
    let kib: u64 = words.next()?.parse().ok()?;
    // The kernel always writes kB; anything else is a format we do not know.
    (words.next() == Some("kB")).then(|| kib.saturating_mul(1024))
}

/// The soft `Max address space` of `/proc/self/limits` in bytes; `None` when unlimited.
fn address_space_limit(limits: &str) -> Option<u64> {
    let line = limits
        .lines()
        .find(|l| l.starts_with("Max address space"))?;
    line["Max address space".len()..]
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Room left under the memory limit of the cgroup named in `/proc/self/cgroup`
/// (`cgroup_file`), read through `read`; `None` without a limit.
fn cgroup_room(cgroup_file: &str, read: impl Fn(&str) -> Option<String>) -> Option<u64> {
    let number = |t: Option<String>| t.and_then(|t| t.trim().parse::<u64>().ok());
    for line in cgroup_file.lines() {
        let mut parts = line.splitn(3, ':');
        let (_, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        let (limit, usage) = if controllers.is_empty() {
            let dir = format!("/sys/fs/cgroup{path}");
            (
                number(read(&format!("{dir}/memory.max"))),
                number(read(&format!("{dir}/memory.current"))),
            )
        } else if controllers.split(',').any(|c| c == "memory") {
            let dir = format!("/sys/fs/cgroup/memory{path}");
            (
                number(read(&format!("{dir}/memory.limit_in_bytes"))),
                number(read(&format!("{dir}/memory.usage_in_bytes"))),
            )
        } else {
            continue;
        };
        // v1 writes a huge number for "no limit"; v2 writes "max", which does not parse.
        if let Some(limit) = limit.filter(|&l| l < 1 << 60) {
            return Some(limit.saturating_sub(usage.unwrap_or(0)));
        }
    }
    None
}

/// An allocation sized by a count from the user or a file that this process cannot
/// make: more than half of [`available_bytes`], or a size that overflows.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{what}: {count} × {bytes_each} bytes {}; ask for fewer", need_text(*.need, *.available))]
pub struct TooLarge {
    /// What was asked for, as the user named it.
    pub what: String,
    /// How many items.
    pub count: u64,
    /// Bytes per item.
    pub bytes_each: u64,
    /// Bytes needed (saturated at `u64::MAX` when the product overflows).
    pub need: u64,
    /// [`available_bytes`] when checked.
    pub available: u64,
}

/// The need against what is available, in words.
fn need_text(need: u64, available: u64) -> String {
    let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
    if need == u64::MAX {
        "overflow a 64-bit size".into()
    } else {
        format!(
            "need {:.2} GiB, more than half of the {:.2} GiB this process may still allocate",
            gib(need),
            gib(available)
        )
    }
}

/// Refuses `count` items of `bytes_each` bytes when they need more than half of the
/// memory this process may still allocate (or their size overflows). Call it before
/// any allocation whose size comes from the user or a file.
pub fn check_alloc(what: &str, count: u64, bytes_each: u64) -> Result<(), TooLarge> {
    check_alloc_within(what, count, bytes_each, available_bytes())
}

/// [`check_alloc`] against a given amount of available memory.
pub fn check_alloc_within(
    what: &str,
    count: u64,
    bytes_each: u64,
    available: u64,
) -> Result<(), TooLarge> {
    let need = count.saturating_mul(bytes_each);
    if need > available / 2 {
        return Err(TooLarge {
            what: what.to_string(),
            count,
            bytes_each,
            need,
            available,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// glibc accepts both thresholds (the block size is its 64-bit maximum); other C
    /// libraries are left alone.
    #[test]
    fn glibc_keeps_freed_memory_when_asked() {
        assert_eq!(
            retain_freed_memory(),
            cfg!(all(target_os = "linux", target_env = "gnu"))
        );
        // Asking again changes nothing and is accepted again.
        assert_eq!(
            retain_freed_memory(),
            cfg!(all(target_os = "linux", target_env = "gnu"))
        );
    }

    #[test]
    fn proc_files_parse() {
        let meminfo = "MemTotal:       24683612 kB\nMemAvailable:   1000 kB\n";
        assert_eq!(meminfo_kib(meminfo, "MemAvailable:"), Some(1_024_000));
        assert_eq!(meminfo_kib("MemAvailable: 12 MB\n", "MemAvailable:"), None);
        let limits =
            "Max cpu time              unlimited            unlimited            seconds\n\
                      Max address space         2147483648           unlimited            bytes\n";
        assert_eq!(address_space_limit(limits), Some(2_147_483_648));
        let unlimited =
            "Max address space         unlimited            unlimited            bytes\n";
        assert_eq!(address_space_limit(unlimited), None);
    }

    #[test]
    fn cgroup_limits_of_both_versions() {
        let files = |v2: bool| {
            move |p: &str| -> Option<String> {
                match (v2, p) {
                    (true, "/sys/fs/cgroup/a/memory.max") => Some("1073741824\n".into()),
                    (true, "/sys/fs/cgroup/a/memory.current") => Some("73741824\n".into()),
                    (false, "/sys/fs/cgroup/memory/b/memory.limit_in_bytes") => {
                        Some("2000\n".into())
                    }
                    (false, "/sys/fs/cgroup/memory/b/memory.usage_in_bytes") => {
                        Some("500\n".into())
                    }
                    _ => None,
                }
            }
        };
        assert_eq!(cgroup_room("0::/a\n", files(true)), Some(1_000_000_000));
        assert_eq!(cgroup_room("4:memory:/b\n0::/\n", files(false)), Some(1500));
        // v2 without a limit writes "max".
        let unlimited = |p: &str| (p == "/sys/fs/cgroup/c/memory.max").then(|| "max\n".to_string());
        assert_eq!(cgroup_room("0::/c\n", unlimited), None);
        assert!(available_bytes() > 0);
    }

    #[test]
    fn the_guard_refuses_overflow_and_more_than_half() {
        assert!(check_alloc_within("rays", 10, 40, 1000).is_ok());
        let e = check_alloc_within("rays", 13, 40, 1000).expect_err("520 > 500");
        assert_eq!(e.need, 520);
        let e = check_alloc_within("--rays 18446744073709551615", u64::MAX, 40, 1 << 40)
            .expect_err("overflow");
        assert_eq!(e.need, u64::MAX);
        assert!(
            e.to_string().starts_with("--rays 18446744073709551615: "),
            "{e}"
        );
    }
}
