//! The machine a measurement ran on: the CPU model and SIMD flags, and the target
//! features this build was compiled with (which is what the engine's and obvhs's code
//! use: neither dispatches on the CPU at run time).

/// The CPU model, from the first `model name` line of `/proc/cpuinfo` (`None` where
/// there is no such file or line).
pub fn cpu_model() -> Option<String> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    info.lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_string())
}

/// The SIMD flags that matter to ray tracers, in order of width.
const SIMD_FLAGS: [&str; 10] = [
    "sse2", "sse4_1", "sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512bw", "avx512vl",
];

/// Whether the CPU has `flag`, as `/proc/cpuinfo` names it (`avx2`, `sse4_2`), by
/// run-time detection.
pub fn cpu_has(flag: &str) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        match flag {
            "sse2" => std::arch::is_x86_feature_detected!("sse2"),
            "sse4_1" => std::arch::is_x86_feature_detected!("sse4.1"),
            "sse4_2" => std::arch::is_x86_feature_detected!("sse4.2"),
            "avx" => std::arch::is_x86_feature_detected!("avx"),
            "avx2" => std::arch::is_x86_feature_detected!("avx2"),
            "fma" => std::arch::is_x86_feature_detected!("fma"),
            "avx512f" => std::arch::is_x86_feature_detected!("avx512f"),
            "avx512dq" => std::arch::is_x86_feature_detected!("avx512dq"),
            "avx512bw" => std::arch::is_x86_feature_detected!("avx512bw"),
            "avx512vl" => std::arch::is_x86_feature_detected!("avx512vl"),
            _ => false,
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = flag;
        false
    }
}

/// The CPU's SIMD flags among SSE2 … AVX-512.
pub fn cpu_simd_flags() -> Vec<&'static str> {
    SIMD_FLAGS.into_iter().filter(|f| cpu_has(f)).collect()
}

/// The SIMD target features this build was compiled with (`-C target-cpu` or
/// `-C target-feature`; the default x86-64 target has SSE2 only). The engine and
/// obvhs (through glam) use exactly these.
pub fn build_simd_features() -> Vec<&'static str> {
    let all = [
        ("sse2", cfg!(target_feature = "sse2")),
        ("sse4_1", cfg!(target_feature = "sse4.1")),
        ("sse4_2", cfg!(target_feature = "sse4.2")),
        ("avx", cfg!(target_feature = "avx")),
        ("avx2", cfg!(target_feature = "avx2")),
        ("fma", cfg!(target_feature = "fma")),
        ("avx512f", cfg!(target_feature = "avx512f")),
        ("neon", cfg!(target_feature = "neon")),
    ];
    all.into_iter().filter(|f| f.1).map(|f| f.0).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_build_features_are_ones_the_cpu_has() {
        // A binary runs only where its target features are present.
        for f in build_simd_features() {
            if f != "neon" {
                assert!(cpu_has(f), "{f}");
            }
        }
        assert!(!cpu_has("no-such-flag"));
    }
}
