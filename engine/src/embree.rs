//! Intel Embree 3 as a peer of the engine's schemes (the cargo feature `embree`): a
//! small hand-written binding to the system's `libembree3`, used the way an Embree user
//! would trace these scenes. Spheres go into one `RTC_GEOMETRY_TYPE_SPHERE_POINT`
//! geometry (centre and radius as `RTC_FORMAT_FLOAT4`), triangles into one
//! `RTC_GEOMETRY_TYPE_TRIANGLE` mesh, and rays are traced with `rtcIntersect1`: Embree's
//! native path, no user-geometry callbacks. It counts nothing.
//!
//! Every Embree call is followed by `rtcGetDeviceError`; errors come back as
//! [`EmbreeError`], with the message Embree gave to the device's error callback.

use crate::geom::Ray;
use crate::object::Object;
use crate::trace::Hit;
use std::ffi::{c_char, c_void, CStr, CString};
use std::ptr::NonNull;
use std::sync::atomic::{AtomicIsize, Ordering};
use std::sync::{Arc, Mutex};

/// The C interface of Embree 3.13 (`/usr/include/embree3`), only the calls used here.
mod ffi {
    use std::ffi::{c_char, c_void};

    /// `RTCDevice`, `RTCScene`, `RTCGeometry`: opaque handles.
    pub type Handle = *mut c_void;

    /// `RTC_INVALID_GEOMETRY_ID`.
    pub const INVALID_GEOMETRY_ID: u32 = u32::MAX;
    /// `RTC_GEOMETRY_TYPE_TRIANGLE`.
    pub const GEOMETRY_TYPE_TRIANGLE: u32 = 0;
    /// `RTC_GEOMETRY_TYPE_SPHERE_POINT`.
    pub const GEOMETRY_TYPE_SPHERE_POINT: u32 = 50;
    /// `RTC_BUFFER_TYPE_INDEX`.
    pub const BUFFER_TYPE_INDEX: u32 = 0;
    /// `RTC_BUFFER_TYPE_VERTEX`.
    pub const BUFFER_TYPE_VERTEX: u32 = 1;
    /// `RTC_FORMAT_UINT3`.
    pub const FORMAT_UINT3: u32 = 0x5003;
    /// `RTC_FORMAT_FLOAT3`.
    pub const FORMAT_FLOAT3: u32 = 0x9003;
    /// `RTC_FORMAT_FLOAT4`.
    pub const FORMAT_FLOAT4: u32 = 0x9004;
    /// `RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT`.
    pub const INTERSECT_CONTEXT_FLAG_INCOHERENT: u32 = 0;
    /// `RTC_DEVICE_PROPERTY_VERSION`.
    pub const DEVICE_PROPERTY_VERSION: u32 = 0;
    /// `RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED`.
    pub const DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED: u32 = 32;
    /// `RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED`.
    pub const DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED: u32 = 33;
    /// `RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED`.
    pub const DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED: u32 = 34;

    /// `struct RTCRay` (`rtcore_ray.h`): 48 bytes, 16-byte aligned.
    #[repr(C, align(16))]
    #[derive(Clone, Copy, Debug)]
    pub struct RtcRay {
        pub org: [f32; 3],
        pub tnear: f32,
        pub dir: [f32; 3],
        pub time: f32,
        pub tfar: f32,
        pub mask: u32,
        pub id: u32,
        pub flags: u32,
    }

    /// `struct RTCHit` with `RTC_MAX_INSTANCE_LEVEL_COUNT` = 1: 32 bytes, 16-byte
    /// aligned.
    #[repr(C, align(16))]
    #[derive(Clone, Copy, Debug)]
    pub struct RtcHit {
        pub ng: [f32; 3],
        pub u: f32,
        pub v: f32,
        pub prim_id: u32,
        pub geom_id: u32,
        pub inst_id: [u32; 1],
    }

    /// `struct RTCRayHit`: the ray, then the hit.
    #[repr(C)]
    #[derive(Clone, Copy, Debug)]
    pub struct RtcRayHit {
        pub ray: RtcRay,
        pub hit: RtcHit,
    }

    /// `struct RTCIntersectContext` with one instance level and `RTC_MIN_WIDTH` off.
    #[repr(C)]
    pub struct RtcIntersectContext {
        pub flags: u32,
        pub filter: Option<unsafe extern "C" fn(*const c_void)>,
        pub inst_id: [u32; 1],
    }

    /// `struct RTCRay8`: eight rays, one array per field, 32-byte aligned.
    #[repr(C, align(32))]
    #[derive(Clone, Copy, Debug, Default)]
    pub struct RtcRay8 {
        pub org_x: [f32; 8],
        pub org_y: [f32; 8],
        pub org_z: [f32; 8],
        pub tnear: [f32; 8],
        pub dir_x: [f32; 8],
        pub dir_y: [f32; 8],
        pub dir_z: [f32; 8],
        pub time: [f32; 8],
        pub tfar: [f32; 8],
        pub mask: [u32; 8],
        pub id: [u32; 8],
        pub flags: [u32; 8],
    }

    /// `struct RTCHit8` with one instance level.
    #[repr(C, align(32))]
    #[derive(Clone, Copy, Debug, Default)]
    pub struct RtcHit8 {
        pub ng_x: [f32; 8],
        pub ng_y: [f32; 8],
        pub ng_z: [f32; 8],
        pub u: [f32; 8],
        pub v: [f32; 8],
        pub prim_id: [u32; 8],
        pub geom_id: [u32; 8],
        pub inst_id: [[u32; 8]; 1],
    }

    /// `struct RTCRayHit8`.
    #[repr(C, align(32))]
    #[derive(Clone, Copy, Debug, Default)]
    pub struct RtcRayHit8 {
        pub ray: RtcRay8,
        pub hit: RtcHit8,
    }

    /// The `valid` mask of `rtcIntersect8`: -1 for an active lane, 0 for an inactive
    /// one; 32-byte aligned.
    #[repr(C, align(32))]
    #[derive(Clone, Copy, Debug, Default)]
    pub struct Valid8(pub [i32; 8]);

    /// `RTCErrorFunction`.
    pub type ErrorFunction = unsafe extern "C" fn(*mut c_void, u32, *const c_char);
    /// `RTCMemoryMonitorFunction`.
    pub type MemoryMonitorFunction = unsafe extern "C" fn(*mut c_void, isize, bool) -> bool;

    const _: () = {
        assert!(std::mem::size_of::<RtcRay>() == 48);
        assert!(std::mem::size_of::<RtcHit>() == 32);
        assert!(std::mem::size_of::<RtcRayHit>() == 80);
        assert!(std::mem::align_of::<RtcRayHit>() == 16);
        assert!(std::mem::size_of::<RtcIntersectContext>() == 24);
        assert!(std::mem::size_of::<RtcRay8>() == 384);
        assert!(std::mem::size_of::<RtcHit8>() == 256);
        assert!(std::mem::size_of::<RtcRayHit8>() == 640);
        assert!(std::mem::align_of::<RtcRayHit8>() == 32);
    };

    #[link(name = "embree3")]
    extern "C" {
        pub fn rtcNewDevice(config: *const c_char) -> Handle;
        pub fn rtcReleaseDevice(device: Handle);
        pub fn rtcGetDeviceError(device: Handle) -> u32;
        pub fn rtcGetDeviceProperty(device: Handle, prop: u32) -> isize;
        pub fn rtcSetDeviceErrorFunction(
            device: Handle,
            f: Option<ErrorFunction>,
            user: *mut c_void,
        );
        pub fn rtcSetDeviceMemoryMonitorFunction(
            device: Handle,
            f: Option<MemoryMonitorFunction>,
            user: *mut c_void,
        );
        pub fn rtcNewScene(device: Handle) -> Handle;
        pub fn rtcReleaseScene(scene: Handle);
        pub fn rtcAttachGeometry(scene: Handle, geometry: Handle) -> u32;
        pub fn rtcCommitScene(scene: Handle);
        pub fn rtcNewGeometry(device: Handle, kind: u32) -> Handle;
        pub fn rtcReleaseGeometry(geometry: Handle);
        pub fn rtcCommitGeometry(geometry: Handle);
        pub fn rtcSetNewGeometryBuffer(
            geometry: Handle,
            kind: u32,
            slot: u32,
            format: u32,
            byte_stride: usize,
            item_count: usize,
        ) -> *mut c_void;
        pub fn rtcIntersect1(
            scene: Handle,
            context: *mut RtcIntersectContext,
            rayhit: *mut RtcRayHit,
        );
        pub fn rtcIntersect8(
            valid: *const Valid8,
            scene: Handle,
            context: *mut RtcIntersectContext,
            rayhit: *mut RtcRayHit8,
        );
    }
}

/// An Embree error code (`enum RTCError`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorCode {
    /// `RTC_ERROR_UNKNOWN`.
    Unknown,
    /// `RTC_ERROR_INVALID_ARGUMENT`.
    InvalidArgument,
    /// `RTC_ERROR_INVALID_OPERATION`.
    InvalidOperation,
    /// `RTC_ERROR_OUT_OF_MEMORY`.
    OutOfMemory,
    /// `RTC_ERROR_UNSUPPORTED_CPU`.
    UnsupportedCpu,
    /// `RTC_ERROR_CANCELLED`.
    Cancelled,
    /// A code this binding does not know.
    Other(u32),
}

impl ErrorCode {
    /// The code for `rtcGetDeviceError`'s value, `None` for `RTC_ERROR_NONE`.
    fn of(code: u32) -> Option<Self> {
        Some(match code {
            0 => return None,
            1 => Self::Unknown,
            2 => Self::InvalidArgument,
            3 => Self::InvalidOperation,
            4 => Self::OutOfMemory,
            5 => Self::UnsupportedCpu,
            6 => Self::Cancelled,
            c => Self::Other(c),
        })
    }
}

impl std::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Unknown => write!(f, "unknown error"),
            Self::InvalidArgument => write!(f, "invalid argument"),
            Self::InvalidOperation => write!(f, "invalid operation"),
            Self::OutOfMemory => write!(f, "out of memory"),
            Self::UnsupportedCpu => write!(f, "unsupported CPU"),
            Self::Cancelled => write!(f, "cancelled"),
            Self::Other(c) => write!(f, "error code {c}"),
        }
    }
}

/// Why Embree could not build or trace, or disagreed with the engine.
#[derive(Debug, thiserror::Error)]
pub enum EmbreeError {
    /// An Embree call reported an error.
    #[error("Embree's {call} failed: {code}{}", message.as_deref().map(|m| format!(" ({m})")).unwrap_or_default())]
    Call {
        /// The call, as in the C API.
        call: &'static str,
        /// Its error code.
        code: ErrorCode,
        /// The text Embree gave its error callback, if any.
        message: Option<String>,
    },
    /// The device configuration string contains a NUL byte.
    #[error("the Embree device configuration {0:?} contains a NUL byte")]
    Config(String),
    /// The scene holds objects that Embree's built-in geometries do not cover.
    #[error("the Embree peer takes spheres and triangles only; this scene has {polygons} polygon(s), so the peer is skipped")]
    Unsupported {
        /// How many polygons the scene has.
        polygons: usize,
    },
    /// More objects than Embree's 32-bit primitive ids can name.
    #[error("{0} objects are more than Embree's 32-bit primitive ids can name")]
    TooMany(usize),
    /// Embree's first hits differ from the engine's.
    #[error("Embree and the engine disagree {mismatches} times over {rays} rays traced one at a time and in packets of 8; the first is ray {ray} (in a packet: {in_packets}): Embree {embree:?}, the engine {engine:?}")]
    Mismatch {
        /// Rays compared.
        rays: usize,
        /// Hits that differ, one ray at a time and in packets counted apart.
        mismatches: usize,
        /// The index of the first ray that differs.
        ray: usize,
        /// Whether that was in a packet of eight.
        in_packets: bool,
        /// Embree's hit on it.
        embree: Option<Hit>,
        /// The engine's.
        engine: Option<Hit>,
    },
}

/// What the device's callbacks write: the last error message and the bytes Embree
/// holds. Boxed, so that its address, given to Embree, stays put.
#[derive(Debug, Default)]
struct DeviceState {
    message: Mutex<Option<String>>,
    bytes: AtomicIsize,
}

/// Stores Embree's error text for [`Device::check`].
///
/// # Safety
/// `user` is the `DeviceState` the device was given, alive as long as the device;
/// `text` is null or a NUL-terminated string.
unsafe extern "C" fn on_error(user: *mut c_void, _code: u32, text: *const c_char) {
    if user.is_null() || text.is_null() {
        return;
    }
    // SAFETY: per this function's contract, `user` points at a live `DeviceState` and
    // `text` at a C string for the duration of the call.
    let (state, text) = unsafe { (&*(user as *const DeviceState), CStr::from_ptr(text)) };
    if let Ok(mut m) = state.message.lock() {
        *m = Some(text.to_string_lossy().into_owned());
    }
}

/// Counts the bytes Embree allocates (positive) and frees (negative); never refuses.
///
/// # Safety
/// `user` is the `DeviceState` the device was given, alive as long as the device.
unsafe extern "C" fn on_memory(user: *mut c_void, bytes: isize, _post: bool) -> bool {
    if !user.is_null() {
        // SAFETY: per this function's contract, `user` points at a live `DeviceState`.
        let state = unsafe { &*(user as *const DeviceState) };
        state.bytes.fetch_add(bytes, Ordering::Relaxed);
    }
    true
}

/// The device handle and what its callbacks write, released when the last [`Device`]
/// clone and [`EmbreeScene`] are gone.
#[derive(Debug)]
struct DeviceInner {
    raw: NonNull<c_void>,
    config: String,
    state: Box<DeviceState>,
}

// SAFETY: Embree's device calls used here are thread-safe (the API allows any thread to
// create scenes and query errors), and `DeviceState` is synchronised.
unsafe impl Send for DeviceInner {}
// SAFETY: as for `Send`.
unsafe impl Sync for DeviceInner {}

impl Drop for DeviceInner {
    fn drop(&mut self) {
        // SAFETY: `raw` came from `rtcNewDevice` and this is its one release; the scenes
        // made from it hold their own references to it.
        unsafe { ffi::rtcReleaseDevice(self.raw.as_ptr()) };
    }
}

/// An Embree device. Clones share it.
#[derive(Clone, Debug)]
pub struct Device(Arc<DeviceInner>);

/// The device configuration of the peer: one build thread, as the engine's builds are
/// timed.
pub const ONE_THREAD: &str = "threads=1";

impl Device {
    /// A device with the configuration string `config` (e.g. [`ONE_THREAD`]).
    pub fn new(config: &str) -> Result<Self, EmbreeError> {
        let c = CString::new(config).map_err(|_| EmbreeError::Config(config.to_string()))?;
        // SAFETY: `c` is a valid C string for the call; Embree copies what it needs.
        let raw = unsafe { ffi::rtcNewDevice(c.as_ptr()) };
        let Some(raw) = NonNull::new(raw) else {
            // SAFETY: with a null device, rtcGetDeviceError reads this thread's error.
            let code = unsafe { ffi::rtcGetDeviceError(std::ptr::null_mut()) };
            return Err(EmbreeError::Call {
                call: "rtcNewDevice",
                code: ErrorCode::of(code).unwrap_or(ErrorCode::Unknown),
                message: Some(format!("configuration {config:?}")),
            });
        };
        let inner = DeviceInner {
            raw,
            config: config.to_string(),
            state: Box::default(),
        };
        let user = &*inner.state as *const DeviceState as *mut c_void;
        // SAFETY: the device is live; `user` points at the boxed state, which lives as
        // long as the device (it is dropped after `rtcReleaseDevice` in `DeviceInner`'s
        // drop) and which the callbacks only read through shared references.
        unsafe {
            ffi::rtcSetDeviceErrorFunction(raw.as_ptr(), Some(on_error), user);
            ffi::rtcSetDeviceMemoryMonitorFunction(raw.as_ptr(), Some(on_memory), user);
        }
        let d = Self(Arc::new(inner));
        d.check("rtcSetDeviceMemoryMonitorFunction")?;
        Ok(d)
    }

    fn raw(&self) -> ffi::Handle {
        self.0.raw.as_ptr()
    }

    /// The configuration string the device was made with.
    pub fn config(&self) -> &str {
        &self.0.config
    }

    /// The device's pending error after `call`, as an [`EmbreeError`].
    fn check(&self, call: &'static str) -> Result<(), EmbreeError> {
        // SAFETY: the device is live while `self` is.
        let code = unsafe { ffi::rtcGetDeviceError(self.raw()) };
        match ErrorCode::of(code) {
            None => Ok(()),
            Some(code) => Err(EmbreeError::Call {
                call,
                code,
                message: self.0.state.message.lock().ok().and_then(|mut m| m.take()),
            }),
        }
    }

    fn property(&self, prop: u32) -> isize {
        // SAFETY: the device is live; an unknown property only sets the device's error,
        // which `check` would report and this caller ignores.
        let v = unsafe { ffi::rtcGetDeviceProperty(self.raw(), prop) };
        // Clear the error an unsupported property may have left.
        let _ = self.check("rtcGetDeviceProperty");
        v
    }

    /// Embree's version, as `3.13.5`.
    pub fn version(&self) -> String {
        let v = self.property(ffi::DEVICE_PROPERTY_VERSION);
        format!("{}.{}.{}", v / 10000, v / 100 % 100, v % 100)
    }

    /// The widest ray packet the device traces natively: 16, 8, 4 or 1.
    pub fn native_packet_width(&self) -> u32 {
        [
            (ffi::DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED, 16),
            (ffi::DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED, 8),
            (ffi::DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED, 4),
        ]
        .into_iter()
        .find(|&(p, _)| self.property(p) != 0)
        .map_or(1, |(_, w)| w)
    }

    /// The instruction set Embree runs, inferred: Embree 3 does not report it, but it
    /// picks the best of its compiled targets the CPU supports, and its native packet
    /// width follows that choice (16 only with AVX-512, 8 with AVX or AVX2). Debian's
    /// build has the SSE2, SSE4.2, AVX, AVX2 and AVX-512 targets.
    pub fn inferred_isa(&self) -> &'static str {
        match self.native_packet_width() {
            16 => "AVX-512",
            8 if crate::machine::cpu_has("avx2") && crate::machine::cpu_has("fma") => "AVX2",
            8 => "AVX",
            4 if crate::machine::cpu_has("sse4_2") => "SSE4.2",
            4 => "SSE2",
            _ => "scalar",
        }
    }

    /// Bytes Embree holds at present, by its memory monitor.
    pub fn bytes_held(&self) -> isize {
        self.0.state.bytes.load(Ordering::Relaxed)
    }
}

/// A geometry being filled; released on drop (the scene keeps its own reference once
/// attached).
struct Geometry<'d> {
    raw: NonNull<c_void>,
    device: &'d Device,
}

impl<'d> Geometry<'d> {
    fn new(device: &'d Device, kind: u32) -> Result<Self, EmbreeError> {
        // SAFETY: the device is live; `kind` is one of the geometry types above.
        let raw = unsafe { ffi::rtcNewGeometry(device.raw(), kind) };
        device.check("rtcNewGeometry")?;
        let raw = NonNull::new(raw).ok_or(EmbreeError::Call {
            call: "rtcNewGeometry",
            code: ErrorCode::Unknown,
            message: None,
        })?;
        Ok(Self { raw, device })
    }

    /// A new buffer of `count` items of `T` (which has the layout of `format`), filled
    /// from `items`.
    fn fill<T: bytemuck::Pod>(
        &self,
        kind: u32,
        format: u32,
        count: usize,
        items: impl Iterator<Item = T>,
    ) -> Result<(), EmbreeError> {
        let stride = std::mem::size_of::<T>();
        // SAFETY: the geometry is live; Embree allocates `count · stride` bytes (plus
        // its own padding), aligned to 16.
        let ptr = unsafe {
            ffi::rtcSetNewGeometryBuffer(self.raw.as_ptr(), kind, 0, format, stride, count)
        };
        self.device.check("rtcSetNewGeometryBuffer")?;
        if count == 0 {
            return Ok(());
        }
        let ptr = NonNull::new(ptr as *mut T).ok_or(EmbreeError::Call {
            call: "rtcSetNewGeometryBuffer",
            code: ErrorCode::OutOfMemory,
            message: None,
        })?;
        let mut written = 0;
        for (k, item) in items.take(count).enumerate() {
            // SAFETY: the buffer holds `count` items of `stride` bytes, aligned for `T`
            // (16 bytes suffices for f32 and u32 data), owned by the geometry and
            // written by no one else until it is committed; `k < count`.
            unsafe { ptr.as_ptr().add(k).write(item) };
            written += 1;
        }
        debug_assert_eq!(written, count, "every item of an Embree buffer is written");
        Ok(())
    }

    /// Commits the geometry and attaches it to `scene`; returns its geometry id.
    fn attach(self, scene: ffi::Handle) -> Result<u32, EmbreeError> {
        // SAFETY: the geometry and the scene are live and from the same device.
        unsafe { ffi::rtcCommitGeometry(self.raw.as_ptr()) };
        self.device.check("rtcCommitGeometry")?;
        // SAFETY: as above.
        let id = unsafe { ffi::rtcAttachGeometry(scene, self.raw.as_ptr()) };
        self.device.check("rtcAttachGeometry")?;
        Ok(id)
    }
}

impl Drop for Geometry<'_> {
    fn drop(&mut self) {
        // SAFETY: `raw` came from `rtcNewGeometry`; this drops this handle's reference.
        unsafe { ffi::rtcReleaseGeometry(self.raw.as_ptr()) };
    }
}

/// Whether [`EmbreeScene::new`] takes `objects`: spheres and triangles, as many as
/// 32-bit ids can name.
pub fn check_objects(objects: &[Object]) -> Result<(), EmbreeError> {
    let polygons = objects
        .iter()
        .filter(|o| matches!(o, Object::Polygon(_)))
        .count();
    if polygons > 0 {
        return Err(EmbreeError::Unsupported { polygons });
    }
    if u32::try_from(objects.len()).is_err() {
        return Err(EmbreeError::TooMany(objects.len()));
    }
    Ok(())
}

/// A committed Embree scene over a scene's spheres and triangles, and the map from
/// Embree's (geometry, primitive) ids back to object indices.
#[derive(Debug)]
pub struct EmbreeScene {
    raw: NonNull<c_void>,
    /// Object index by primitive id, per geometry id.
    objects_of: Vec<(u32, Vec<u32>)>,
    /// Bytes Embree allocated for the scene (its memory monitor, across the build).
    bytes: usize,
    /// Held, never read: the device's callbacks write its state while the scene is
    /// released, so the device must outlive the scene.
    _device: Device,
}

// SAFETY: a committed scene is immutable here, and `rtcIntersect1` on a committed scene
// is thread-safe (Embree's API allows concurrent traversal).
unsafe impl Send for EmbreeScene {}
// SAFETY: as for `Send`.
unsafe impl Sync for EmbreeScene {}

impl Drop for EmbreeScene {
    fn drop(&mut self) {
        // SAFETY: `raw` came from `rtcNewScene` and this is its one release.
        unsafe { ffi::rtcReleaseScene(self.raw.as_ptr()) };
    }
}

/// The scene being built, released if the build fails part-way.
struct NewScene(NonNull<c_void>);

impl Drop for NewScene {
    fn drop(&mut self) {
        // SAFETY: `self.0` came from `rtcNewScene`; ownership was not passed on.
        unsafe { ffi::rtcReleaseScene(self.0.as_ptr()) };
    }
}

/// Flush-to-zero and denormals-are-zero on this thread while it lives, the previous
/// MXCSR restored when it drops: Embree's guide asks for both on every thread that
/// calls it, for its speed (denormal operands take a slow path on x86). A no-op off
/// x86-64 ([`FlushDenormals::ACTIVE`]). The modes are the thread's own, so the guard
/// stays on the thread that made it.
#[must_use = "the modes are restored when the guard drops"]
pub struct FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
    _this_thread: std::marker::PhantomData<*const ()>,
}

impl FlushDenormals {
    /// Whether the guard sets the modes on this target (x86-64).
    pub const ACTIVE: bool = cfg!(target_arch = "x86_64");

    /// MXCSR's flush-to-zero (bit 15) and denormals-are-zero (bit 6).
    #[cfg(target_arch = "x86_64")]
    const BITS: u32 = (1 << 15) | (1 << 6);

    /// Sets both modes on this thread.
    #[inline]
    #[allow(clippy::new_without_default)] // A guard with an effect: made on purpose.
    pub fn new() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            let mut saved = 0u32;
            // SAFETY: stmxcsr stores the 32-bit MXCSR at the address, a live local;
            // ldmxcsr loads a value with only the two mode bits changed, which every
            // x86-64 CPU defines (DAZ since the Pentium 4).
            unsafe {
                std::arch::asm!("stmxcsr [{}]", in(reg) &mut saved, options(nostack, preserves_flags));
                let flushed = saved | Self::BITS;
                std::arch::asm!("ldmxcsr [{}]", in(reg) &flushed, options(nostack, readonly, preserves_flags));
            }
            Self {
                saved,
                _this_thread: std::marker::PhantomData,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Self {
            _this_thread: std::marker::PhantomData,
        }
    }
}

impl Drop for FlushDenormals {
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: restores the MXCSR value stmxcsr read on this thread.
        unsafe {
            std::arch::asm!("ldmxcsr [{}]", in(reg) &self.saved, options(nostack, readonly, preserves_flags));
        }
    }
}

impl EmbreeScene {
    /// Builds Embree's structure over `objects` on `device` (default build quality and
    /// scene flags, flush-to-zero and denormals-are-zero set while it builds): spheres
    /// as one sphere-point geometry, triangles as one mesh.
    /// Polygons are refused ([`EmbreeError::Unsupported`]).
    pub fn new(device: &Device, objects: &[Object]) -> Result<Self, EmbreeError> {
        check_objects(objects)?;
        let before = device.bytes_held();
        // SAFETY: the device is live.
        let raw = unsafe { ffi::rtcNewScene(device.raw()) };
        device.check("rtcNewScene")?;
        let scene = NewScene(NonNull::new(raw).ok_or(EmbreeError::Call {
            call: "rtcNewScene",
            code: ErrorCode::Unknown,
            message: None,
        })?);
        let pick = |want: fn(&Object) -> bool| -> Vec<u32> {
            (0..objects.len() as u32)
                .filter(|&i| want(&objects[i as usize]))
                .collect()
        };
        let spheres = pick(|o| matches!(o, Object::Sphere { .. }));
        let triangles = pick(|o| matches!(o, Object::Triangle(_)));
        let mut objects_of = Vec::new();
        if !spheres.is_empty() {
            let g = Geometry::new(device, ffi::GEOMETRY_TYPE_SPHERE_POINT)?;
            let data = spheres.iter().map(|&i| match &objects[i as usize] {
                Object::Sphere { center, radius } => [center.x, center.y, center.z, *radius],
                _ => [0.0; 4],
            });
            g.fill(
                ffi::BUFFER_TYPE_VERTEX,
                ffi::FORMAT_FLOAT4,
                spheres.len(),
                data,
            )?;
            objects_of.push((g.attach(scene.0.as_ptr())?, spheres));
        }
        if !triangles.is_empty() {
            let g = Geometry::new(device, ffi::GEOMETRY_TYPE_TRIANGLE)?;
            let verts = triangles.iter().flat_map(|&i| match &objects[i as usize] {
                Object::Triangle(v) => v.map(|p| p.to_array()),
                _ => [[0.0; 3]; 3],
            });
            g.fill(
                ffi::BUFFER_TYPE_VERTEX,
                ffi::FORMAT_FLOAT3,
                3 * triangles.len(),
                verts,
            )?;
            let index = (0..triangles.len() as u32).map(|k| [3 * k, 3 * k + 1, 3 * k + 2]);
            g.fill(
                ffi::BUFFER_TYPE_INDEX,
                ffi::FORMAT_UINT3,
                triangles.len(),
                index,
            )?;
            objects_of.push((g.attach(scene.0.as_ptr())?, triangles));
        }
        {
            let _ftz = FlushDenormals::new();
            // SAFETY: the scene is live and its geometries committed.
            unsafe { ffi::rtcCommitScene(scene.0.as_ptr()) };
        }
        device.check("rtcCommitScene")?;
        let raw = scene.0;
        std::mem::forget(scene);
        Ok(Self {
            raw,
            objects_of,
            bytes: (device.bytes_held() - before).max(0) as usize,
            _device: device.clone(),
        })
    }

    /// Bytes Embree allocated for this scene: the structure and its geometry buffers.
    pub fn bytes(&self) -> usize {
        self.bytes
    }

    /// The first hit of `ray` in `[t_min, t_max]` by `rtcIntersect1`, as an object
    /// index and distance.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let mut ctx = Self::context();
        let mut rh = ffi::RtcRayHit {
            ray: ffi::RtcRay {
                org: ray.origin.to_array(),
                tnear: ray.t_min,
                dir: ray.dir.to_array(),
                time: 0.0,
                tfar: ray.t_max,
                mask: u32::MAX,
                id: 0,
                flags: 0,
            },
            hit: ffi::RtcHit {
                ng: [0.0; 3],
                u: 0.0,
                v: 0.0,
                prim_id: ffi::INVALID_GEOMETRY_ID,
                geom_id: ffi::INVALID_GEOMETRY_ID,
                inst_id: [ffi::INVALID_GEOMETRY_ID],
            },
        };
        // SAFETY: the scene is live and committed; `ctx` is initialised as
        // `rtcInitIntersectContext` does and `rh` is a 16-byte-aligned `RTCRayHit`, both
        // valid for the call.
        unsafe { ffi::rtcIntersect1(self.raw.as_ptr(), &mut ctx, &mut rh) };
        self.hit(rh.hit.geom_id, rh.hit.prim_id, rh.ray.tfar)
    }

    /// A context as `rtcInitIntersectContext` makes it, for incoherent rays.
    #[inline]
    fn context() -> ffi::RtcIntersectContext {
        ffi::RtcIntersectContext {
            flags: ffi::INTERSECT_CONTEXT_FLAG_INCOHERENT,
            filter: None,
            inst_id: [ffi::INVALID_GEOMETRY_ID],
        }
    }

    /// The hit Embree reports as geometry `geom`, primitive `prim` at `t`, as an
    /// object index (none for an invalid geometry: a miss).
    #[inline]
    fn hit(&self, geom: u32, prim: u32, t: f32) -> Option<Hit> {
        if geom == ffi::INVALID_GEOMETRY_ID {
            return None;
        }
        let (_, ids) = self.objects_of.iter().find(|(g, _)| *g == geom)?;
        Some(Hit {
            object: *ids.get(prim as usize)?,
            t,
        })
    }

    /// The first hits of up to eight rays (`rays[..8]`) traced as one packet by
    /// `rtcIntersect8` (lanes past `rays.len()` inactive), as `intersect` gives them.
    #[inline]
    pub fn intersect8(&self, rays: &[Ray]) -> [Option<Hit>; 8] {
        debug_assert!(rays.len() <= 8, "{} rays for a packet of 8", rays.len());
        let mut ctx = Self::context();
        let mut valid = ffi::Valid8::default();
        let mut rh = ffi::RtcRayHit8::default();
        // Inactive lanes keep these: no hit.
        rh.hit.geom_id = [ffi::INVALID_GEOMETRY_ID; 8];
        rh.hit.inst_id = [[ffi::INVALID_GEOMETRY_ID; 8]];
        for (k, r) in rays.iter().take(8).enumerate() {
            valid.0[k] = -1;
            let q = &mut rh.ray;
            (q.org_x[k], q.org_y[k], q.org_z[k]) = (r.origin.x, r.origin.y, r.origin.z);
            (q.dir_x[k], q.dir_y[k], q.dir_z[k]) = (r.dir.x, r.dir.y, r.dir.z);
            (q.tnear[k], q.tfar[k], q.mask[k]) = (r.t_min, r.t_max, u32::MAX);
        }
        // SAFETY: the scene is live and committed; `valid` and `rh` are 32-byte-aligned
        // `int[8]` and `RTCRayHit8`, and `ctx` is initialised as
        // `rtcInitIntersectContext` does, all valid for the call.
        unsafe { ffi::rtcIntersect8(&valid, self.raw.as_ptr(), &mut ctx, &mut rh) };
        std::array::from_fn(|k| self.hit(rh.hit.geom_id[k], rh.hit.prim_id[k], rh.ray.tfar[k]))
    }

    /// Traces `rays` in packets of eight on this thread, keeping nothing, with
    /// flush-to-zero and denormals-are-zero set.
    pub fn trace_each_packet8(&self, rays: &[Ray]) {
        let _ftz = FlushDenormals::new();
        for c in rays.chunks(8) {
            std::hint::black_box(self.intersect8(std::hint::black_box(c)));
        }
    }

    /// Traces every ray of `rays` on this thread, keeping nothing, with flush-to-zero
    /// and denormals-are-zero set: the timed loop of the measurements.
    pub fn trace_each(&self, rays: &[Ray]) {
        let _ftz = FlushDenormals::new();
        for r in rays {
            std::hint::black_box(self.intersect(std::hint::black_box(r)));
        }
    }

    /// Compares Embree's first hits (with flush-to-zero and denormals-are-zero, as they
    /// are timed), one ray at a time ([`Self::intersect`]) and in packets of eight
    /// ([`Self::intersect8`]), with `reference`'s on every ray of `rays`, which is
    /// traced once. [`HitAgreement`] says what counts as the same hit; the agreement
    /// returned covers both ways (the ties and the largest difference of either).
    pub fn check_hits(
        &self,
        objects: &[Object],
        rays: &[Ray],
        mut reference: impl FnMut(&Ray) -> Option<Hit>,
    ) -> Result<HitAgreement, EmbreeError> {
        let (single, packed): (Vec<Option<Hit>>, Vec<Option<Hit>>) = {
            let _ftz = FlushDenormals::new();
            (
                rays.iter().map(|r| self.intersect(r)).collect(),
                rays.chunks(8)
                    .flat_map(|c| self.intersect8(c).into_iter().take(c.len()))
                    .collect(),
            )
        };
        let fresh = HitAgreement {
            rays: rays.len(),
            ..HitAgreement::default()
        };
        let (mut a, mut p) = (fresh, fresh);
        let mut first = None;
        let mut mismatches = 0;
        for (k, r) in rays.iter().enumerate() {
            let ours = reference(r);
            for (agreement, theirs, in_packets) in
                [(&mut a, single[k], false), (&mut p, packed[k], true)]
            {
                if agreement.judge(objects, r, ours, theirs).is_none() {
                    mismatches += 1;
                    first.get_or_insert((k, in_packets, theirs, ours));
                }
            }
        }
        match first {
            None => Ok(HitAgreement {
                ties: a.ties.max(p.ties),
                max_rel_dt: a.max_rel_dt.max(p.max_rel_dt),
                ..a
            }),
            Some((ray, in_packets, embree, engine)) => Err(EmbreeError::Mismatch {
                rays: rays.len(),
                mismatches,
                ray,
                in_packets,
                embree,
                engine,
            }),
        }
    }
}

/// How Embree's first hits compared with the engine's ([`EmbreeScene::check_hits`]).
/// Two hits are the same when their distances agree within [`HitAgreement::REL_T`]
/// (relative, with 1 as the smallest scale) and either the objects are the same or
/// the engine's own test of Embree's object gives a distance that agrees as well
/// (a tie between overlapping objects). Both missing is the same.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HitAgreement {
    /// Rays compared.
    pub rays: usize,
    /// Rays that hit something.
    pub hits: usize,
    /// Hits on different objects at the same distance.
    pub ties: usize,
    /// The largest relative difference between the two distances of a hit.
    pub max_rel_dt: f64,
}

impl HitAgreement {
    /// The relative tolerance on hit distances: Embree's sphere test computes them
    /// along another route than the engine's (Haines et al.).
    pub const REL_T: f64 = 1e-4;

    fn rel(a: f32, b: f32) -> f64 {
        (f64::from(a) - f64::from(b)).abs() / f64::from(a.abs().max(b.abs())).max(1.0)
    }

    /// `Some` when `theirs` is the same hit as `ours`, counting it.
    fn judge(
        &mut self,
        objects: &[Object],
        r: &Ray,
        ours: Option<Hit>,
        theirs: Option<Hit>,
    ) -> Option<()> {
        match (ours, theirs) {
            (None, None) => Some(()),
            (Some(o), Some(t)) => {
                let dt = Self::rel(o.t, t.t);
                if dt > Self::REL_T {
                    return None;
                }
                if o.object != t.object {
                    let own = objects
                        .get(t.object as usize)?
                        .intersect(r, f32::INFINITY)?;
                    if Self::rel(own, o.t) > Self::REL_T {
                        return None;
                    }
                    self.ties += 1;
                }
                self.hits += 1;
                self.max_rel_dt = self.max_rel_dt.max(dt);
                Some(())
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rays::random_rays;
    use crate::scene::poisson::{generate, PoissonParams};
    use glam::Vec3;

    /// The guard flushes a denormal result to zero while it lives, and the thread
    /// computes denormals again once it drops.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn embree_threads_flush_denormals_only_while_the_guard_lives() {
        let mul = |x: f32, y: f32| std::hint::black_box(x) * std::hint::black_box(y);
        let tiny = f32::MIN_POSITIVE;
        let denormal = mul(tiny, 0.5);
        assert!(denormal > 0.0, "denormals before");
        {
            let _g = FlushDenormals::new();
            assert_eq!(mul(tiny, 0.5), 0.0, "a denormal result is flushed to zero");
            // A denormal operand reads as zero, even where the result would be normal.
            assert_eq!(mul(denormal, 16_777_216.0), 0.0, "denormals are zero");
        }
        assert!(mul(tiny, 0.5) > 0.0, "restored");
        assert!(mul(denormal, 16_777_216.0) > 0.0, "restored");
    }

    /// Embree's first hits, one ray at a time and in packets of eight, are brute
    /// force's on every ray of a small Poisson scene.
    #[test]
    fn embree_agrees_with_brute_force_on_poisson_spheres() {
        let scene = generate(&PoissonParams {
            n: 2000,
            rho: 0.05,
            radius: 1.0,
            seed: 3,
        })
        .expect("scene");
        let device = Device::new(ONE_THREAD).expect("device");
        let es = EmbreeScene::new(&device, &scene.objects).expect("embree scene");
        assert!(es.bytes() >= 16 * scene.objects.len(), "{}", es.bytes());
        // 4999 rays: the last packet of eight has three inactive lanes.
        let rays = random_rays(&scene, 4999, 4);
        let brute = |r: &Ray| crate::schemes::brute::closest_hit(&scene.objects, r);
        let a = es
            .check_hits(&scene.objects, &rays, brute)
            .expect("agreement");
        assert!(a.hits > 1000, "{a:?}");
        assert_eq!(a.rays, rays.len(), "{a:?}");
        // Inactive lanes report nothing.
        assert!(es.intersect8(&rays[..3])[3..].iter().all(Option::is_none));
    }

    /// Triangles go into a mesh of their own, mapped back to their object indices.
    #[test]
    fn triangles_and_spheres_map_back_to_their_objects() {
        let objects = vec![
            Object::Triangle([
                Vec3::new(-1.0, -1.0, 5.0),
                Vec3::new(1.0, -1.0, 5.0),
                Vec3::new(0.0, 1.0, 5.0),
            ]),
            Object::Sphere {
                center: Vec3::new(0.0, 0.0, 2.0),
                radius: 0.5,
            },
        ];
        let device = Device::new(ONE_THREAD).expect("device");
        let es = EmbreeScene::new(&device, &objects).expect("embree scene");
        let ray = |x: f32, y: f32| Ray::new(Vec3::new(x, y, 0.0), Vec3::Z).expect("ray");
        let hit = es.intersect(&ray(0.0, 0.0)).expect("sphere hit");
        assert_eq!(hit.object, 1);
        assert!((hit.t - 1.5).abs() < 1e-5, "{hit:?}");
        let hit = es.intersect(&ray(0.3, -0.7)).expect("triangle hit");
        assert_eq!(hit.object, 0);
        assert!((hit.t - 5.0).abs() < 1e-5, "{hit:?}");
        assert_eq!(es.intersect(&ray(3.0, 0.0)), None);
        // The same three in one packet, in other lanes.
        let rays = [ray(3.0, 0.0), ray(0.3, -0.7), ray(0.0, 0.0)];
        let p = es.intersect8(&rays);
        assert_eq!(p[0], None);
        assert_eq!(p[1].map(|h| h.object), Some(0));
        assert_eq!(p[2].map(|h| h.object), Some(1));
        assert_eq!(p[1..3], [es.intersect(&rays[1]), es.intersect(&rays[2])]);
        assert!(!device.version().is_empty());
        assert!(matches!(device.native_packet_width(), 1 | 4 | 8 | 16));
    }

    /// Errors come back as values, with Embree's message: a bad configuration, and a
    /// polygon, which the peer does not take.
    #[test]
    fn errors_are_values() {
        assert!(matches!(
            Device::new("threads=1\0"),
            Err(EmbreeError::Config(_))
        ));
        let device = Device::new(ONE_THREAD).expect("device");
        let square = crate::object::Polygon::new(vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::Y,
        ])
        .expect("polygon");
        let err = EmbreeScene::new(&device, &[Object::Polygon(square)]).expect_err("refused");
        assert!(err.to_string().contains("skipped"), "{err}");
        let empty = EmbreeScene::new(&device, &[]).expect("an empty scene");
        assert_eq!(
            empty.intersect(&Ray::new(Vec3::ZERO, Vec3::X).expect("ray")),
            None
        );
    }
}
