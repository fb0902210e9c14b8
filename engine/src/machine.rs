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

/// One table of the SIMD flags that matter to ray tracers, in order of width: each as
/// `/proc/cpuinfo` names it (`sse4_2`) and as Rust's target features do (`sse4.2`),
/// for both the run-time detection and the compile-time list.
macro_rules! simd_flags {
    ($($name:literal => $feature:tt),* $(,)?) => {
        const SIMD_FLAGS: &[&str] = &[$($name),*];

        /// Whether the CPU has `flag`, as `/proc/cpuinfo` names it (`avx2`, `sse4_2`),
        /// by run-time detection.
        pub fn cpu_has(flag: &str) -> bool {
            #[cfg(target_arch = "x86_64")]
            {
                match flag {
                    $($name => std::arch::is_x86_feature_detected!($feature),)*
                    _ => false,
                }
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                let _ = flag;
                false
            }
        }

        /// The SIMD target features this build was compiled with (`-C target-cpu` or
        /// `-C target-feature`; the default x86-64 target has SSE2 only), and NEON on
        /// ARM. The engine and obvhs (through glam) use exactly these.
        pub fn build_simd_features() -> Vec<&'static str> {
            let mut out: Vec<&'static str> = [$(($name, cfg!(target_feature = $feature))),*]
                .into_iter()
                .filter(|f| f.1)
                .map(|f| f.0)
                .collect();
            if cfg!(target_feature = "neon") {
                out.push("neon");
            }
            out
        }
    };
}

simd_flags! {
    "sse2" => "sse2",
    "sse4_1" => "sse4.1",
    "sse4_2" => "sse4.2",
    "avx" => "avx",
    "avx2" => "avx2",
    "fma" => "fma",
    "avx512f" => "avx512f",
    "avx512dq" => "avx512dq",
    "avx512bw" => "avx512bw",
    "avx512vl" => "avx512vl",
}

/// The CPU's SIMD flags among SSE2 … AVX-512.
pub fn cpu_simd_flags() -> Vec<&'static str> {
    SIMD_FLAGS.iter().copied().filter(|f| cpu_has(f)).collect()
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
