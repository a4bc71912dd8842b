//! The JNI fast path: `dev.lodestone.NativeSensors.pushImuBatch(handle, sensor, timestampsNs,
//! values, count)` — one call per batch of primitive arrays, no boxing (uniffi passes a
//! `List<Float>` of boxed floats, which costs more than the filter at 50–200 Hz).
//!
//! The handle comes from `PositioningSession.nativeHandle()` and is resolved through the
//! session registry of weak references: a closed session's or a forged handle throws
//! `IllegalStateException`, bad arrays or an unknown sensor `IllegalArgumentException`; a panic
//! is caught by `with_env` and thrown as `RuntimeException`. Nothing unwinds into the JVM.

// The JVM finds native methods by their exact unmangled symbol names, which only
// `#[unsafe(no_mangle)]` gives; no other unsafe code is in this module.
#![allow(unsafe_code)]

use crate::error::LodestoneError;
use crate::session::resolve;
use jni::EnvUnowned;
use jni::objects::{JClass, JFloatArray, JLongArray};
use jni::strings::JNIString;
use jni::sys::{jint, jlong};

/// `NativeSensors.pushImuBatch`: returns the number of samples used.
#[unsafe(no_mangle)]
pub extern "system" fn Java_dev_lodestone_NativeSensors_pushImuBatch<'caller>(
    mut unowned_env: EnvUnowned<'caller>,
    _class: JClass<'caller>,
    handle: jlong,
    sensor: jint,
    timestamps_ns: JLongArray<'caller>,
    values: JFloatArray<'caller>,
    count: jint,
) -> jint {
    unowned_env
        .with_env(|env| -> jni::errors::Result<jint> {
            let outcome = (|| {
                let core = resolve(handle)?;
                let stride = crate::session::sensor_stride(sensor)
                    .ok_or_else(|| LodestoneError::input(format!("unknown sensor id {sensor}")))?;
                let n = usize::try_from(count).map_err(|_| LodestoneError::input("count < 0"))?;
                let (tl, vl) = (timestamps_ns.len(env).unwrap_or(0), values.len(env).unwrap_or(0));
                if tl < n || vl < n * stride {
                    return Err(LodestoneError::input(format!(
                        "count {n} needs {n} timestamps and {} values, arrays have {tl} and {vl}",
                        n * stride
                    )));
                }
                let mut ts = vec![0i64; n];
                let mut vs = vec![0f32; n * stride];
                timestamps_ns
                    .get_region(env, 0, &mut ts)
                    .map_err(|e| LodestoneError::Internal { reason: e.to_string() })?;
                values
                    .get_region(env, 0, &mut vs)
                    .map_err(|e| LodestoneError::Internal { reason: e.to_string() })?;
                core.push_batch(sensor, &ts, &vs)
            })();
            match outcome {
                Ok(k) => Ok(k as jint),
                Err(e) => {
                    let class = match e {
                        LodestoneError::StaleHandle { .. } | LodestoneError::Stopped => {
                            "java/lang/IllegalStateException"
                        }
                        LodestoneError::InvalidInput { .. } => "java/lang/IllegalArgumentException",
                        _ => "java/lang/RuntimeException",
                    };
                    env.throw_new(JNIString::from(class), JNIString::from(e.to_string()))?;
                    Ok(0)
                }
            }
        })
        .resolve::<jni::errors::ThrowRuntimeExAndDefault>()
}
