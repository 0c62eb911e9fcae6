//! Scalar math for the core: one place where every transcendental function
//! is chosen.
//!
//! By default each function is `libm`'s, which is pure Rust and gives the same
//! bits on every target. With the `micromath` feature the trigonometric,
//! exponential and logarithmic functions use `micromath`'s fast
//! approximations instead (smaller, faster, less accurate); `sqrt` stays
//! exact in both. Nothing here calls `std`.
//!
//! # Examples
//!
//! ```
//! use firmware::math::{wrap_angle, PI};
//! assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-5 || (wrap_angle(3.0 * PI) + PI).abs() < 1e-5);
//! assert!((wrap_angle(0.5) - 0.5).abs() < 1e-7);
//! ```

/// π as `f32`.
pub const PI: f32 = core::f32::consts::PI;
/// 2π as `f32`.
pub const TAU: f32 = core::f32::consts::TAU;

#[cfg(not(feature = "micromath"))]
mod imp {
    /// Sine of `x` radians.
    #[inline]
    pub fn sin(x: f32) -> f32 {
        libm::sinf(x)
    }
    /// Cosine of `x` radians.
    #[inline]
    pub fn cos(x: f32) -> f32 {
        libm::cosf(x)
    }
    /// Four-quadrant arctangent of `y / x`, radians in `[-π, π]`.
    #[inline]
    pub fn atan2(y: f32, x: f32) -> f32 {
        libm::atan2f(y, x)
    }
    /// `e^x`.
    #[inline]
    pub fn exp(x: f32) -> f32 {
        libm::expf(x)
    }
    /// Natural logarithm.
    #[inline]
    pub fn ln(x: f32) -> f32 {
        libm::logf(x)
    }
}

#[cfg(feature = "micromath")]
mod imp {
    use micromath::F32Ext;
    /// Sine of `x` radians.
    #[inline]
    pub fn sin(x: f32) -> f32 {
        F32Ext::sin(x)
    }
    /// Cosine of `x` radians.
    #[inline]
    pub fn cos(x: f32) -> f32 {
        F32Ext::cos(x)
    }
    /// Four-quadrant arctangent of `y / x`, radians in `[-π, π]`.
    #[inline]
    pub fn atan2(y: f32, x: f32) -> f32 {
        F32Ext::atan2(y, x)
    }
    /// `e^x`.
    #[inline]
    pub fn exp(x: f32) -> f32 {
        F32Ext::exp(x)
    }
    /// Natural logarithm.
    #[inline]
    pub fn ln(x: f32) -> f32 {
        F32Ext::ln(x)
    }
}

pub use imp::{atan2, cos, exp, ln, sin};

/// Square root (always `libm`'s correctly rounded `sqrtf`).
#[inline]
pub fn sqrt(x: f32) -> f32 {
    libm::sqrtf(x)
}

/// Wraps an angle in radians to `[-π, π]`.
///
/// Exact for inputs already in range (they are returned unchanged) and for
/// one wrap either way, which is every case the core produces; larger inputs
/// are reduced with `remainderf`.
#[inline]
pub fn wrap_angle(a: f32) -> f32 {
    if (-PI..=PI).contains(&a) {
        a
    } else if a > PI && a <= 3.0 * PI {
        // (PI, 3PI]: one wrap down.
        a - TAU
    } else if (-3.0 * PI..-PI).contains(&a) {
        a + TAU
    } else {
        libm::remainderf(a, TAU)
    }
}

/// The absolute value of `x` (no `std` needed).
#[inline]
pub fn abs(x: f32) -> f32 {
    libm::fabsf(x)
}
