// Events per second into a PositioningSession on the desktop JVM: per-sample uniffi calls
// (JNA), uniffi batches (boxed List<Float>) and JNI batches (float[] / long[]).
// Run: bash scripts/bench-bindings.sh [SECONDS_OF_DATA [tracking]] (tracking: a start position,
// so the filter works behind every sample)

import dev.lodestone.*
import java.io.File
import kotlin.math.PI
import kotlin.math.sin

fun main(args: Array<String>) {
    val map = File(System.getenv("LODESTONE_TEST_MAP")!!).readBytes()
    val seconds = args.firstOrNull()?.toInt() ?: 600
    val n = seconds * 200 // a 200 Hz accelerometer
    val t = LongArray(n) { 1_000_000_000L + it * 5_000_000L }
    val v = FloatArray(3 * n) { i -> val k = i / 3; val s = k * 0.005
        when (i % 3) { 0 -> (0.3 * sin(2 * PI * 0.9 * s)).toFloat(); 1 -> (0.8 * sin(2 * PI * 1.8 * s)).toFloat()
            else -> (9.81 + 1.5 * sin(2 * PI * 1.8 * s)).toFloat() } }
    val cfg = sessionConfigDefault()
    // Without a start position the particle filter stays idle: what is left per sample is
    // the crossing, validation, time ordering and the gait odometry (the Rust side of that is
    // `cargo bench -p lodestone-ffi --bench session`).
    val tracking = args.getOrNull(1) == "tracking"
    println(if (tracking) "tracking (1000 particles move on every step)" else "odometry only (no start position)")
    fun run(name: String, body: (PositioningSession) -> Unit): Double {
        val s = PositioningSession(map, cfg)
        if (tracking) s.setPosition(t[0], 20.0, 11.5, 1.0)
        val t0 = System.nanoTime()
        body(s)
        val dt = (System.nanoTime() - t0) * 1e-9
        check(s.stats().eventsAccepted == n.toULong()) { "accepted ${s.stats().eventsAccepted}" }
        s.close()
        val rate = n / dt
        println("%-44s %12.0f events/s  (%.2f µs per event)".format(name, rate, 1e6 / rate))
        return rate
    }
    repeat(2) { // the first round warms the JIT up
        val single = run("uniffi, one call per sample") { s ->
            for (i in 0 until n) s.pushAccelerometer(t[i], v[3 * i], v[3 * i + 1], v[3 * i + 2])
        }
        val boxed = run("uniffi pushImuBatch, 64 per call (boxed lists)") { s ->
            for (a in 0 until n step 64) {
                val b = minOf(n, a + 64)
                s.pushImuBatch(NativeSensors.ACCELEROMETER, t.slice(a until b), v.slice(3 * a until 3 * b))
            }
        }
        val jni = run("JNI pushImuBatch, 64 per call (primitive arrays)") { s ->
            val tb = LongArray(64); val vb = FloatArray(192)
            for (a in 0 until n step 64) {
                val k = minOf(64, n - a)
                System.arraycopy(t, a, tb, 0, k); System.arraycopy(v, 3 * a, vb, 0, 3 * k)
                NativeSensors.pushImuBatch(s.nativeHandle(), NativeSensors.ACCELEROMETER, tb, vb, k)
            }
        }
        println("JNI batches vs per-sample uniffi: %.1fx; vs uniffi batches: %.1fx".format(jni / single, jni / boxed))
        // The barometer: validated and time-ordered, but no filter work behind it — what is
        // left is mostly the crossing.
        val p = FloatArray(n) { 1013.25f }
        val pSingle = run("pressure: uniffi, one call per sample") { s ->
            for (i in 0 until n) s.pushPressure(t[i], p[i])
        }
        val pJni = run("pressure: JNI pushImuBatch, 64 per call") { s ->
            val tb = LongArray(64); val vb = FloatArray(64)
            for (a in 0 until n step 64) {
                val k = minOf(64, n - a)
                System.arraycopy(t, a, tb, 0, k); System.arraycopy(p, a, vb, 0, k)
                NativeSensors.pushImuBatch(s.nativeHandle(), NativeSensors.PRESSURE, tb, vb, k)
            }
        }
        println("pressure, JNI batches vs per-sample uniffi: %.1fx".format(pJni / pSingle))
    }
}
