// The phone SDK from Kotlin on the desktop JVM: the generated uniffi bindings (through JNA) and
// the JNI batch path, against the real library. Doubles as API samples. Run by
// scripts/test-bindings.sh, which builds the library, a map of the simulated office
// (LODESTONE_TEST_MAP) and these bindings.

import dev.lodestone.*
import java.io.File
import java.util.concurrent.CopyOnWriteArrayList
import kotlin.concurrent.thread
import kotlin.math.PI
import kotlin.math.sin
import org.junit.Assert.*
import org.junit.Test
import kotlinx.coroutines.flow.first
import kotlinx.coroutines.flow.take
import kotlinx.coroutines.flow.toList
import kotlinx.coroutines.runBlocking
import kotlinx.coroutines.async
import kotlinx.coroutines.Dispatchers

class SessionTest {
    private val map: ByteArray = File(System.getenv("LODESTONE_TEST_MAP") ?: error("LODESTONE_TEST_MAP not set")).readBytes()
    private val config = sessionConfigDefault().copy(particles = 300u)
    /** Two floors of the office (ordinals 0 "Ground", 1 "First"), georeferenced at 47.3769 N 8.5417 E. */
    private val venue: ByteArray = File(System.getenv("LODESTONE_TEST_VENUE") ?: error("LODESTONE_TEST_VENUE not set")).readBytes()

    @Test
    fun aVenueGivesFloorAndLatitudeLongitude() {
        PositioningSession(venue, config).use { s ->
            assertEquals(listOf(0 to "Ground", 1 to "First"), s.floors().map { it.ordinal to it.name })
            assertEquals("office", s.venueId())
            s.setPositionOnFloor(1_000_000_000L, 1, 20.0, 11.5, 1.0)
            s.flush()
            val p = s.estimate()!!
            assertEquals(1, p.floor)
            assertEquals("First", p.floorName)
            assertEquals(1.0, p.floorProbability!!, 1e-12)
            // x m east and y m north of the origin (WGS84 metres per degree at 47.3769°), to 1 mm.
            assertEquals(47.3769 + p.yM / 111_178.19, p.latitudeDeg!!, 1e-8)
            assertEquals(8.5417 + p.xM / 75_519.51, p.longitudeDeg!!, 1e-8)
            assertEquals(20.0, p.xM, 1.0)
            assertThrows(LodestoneException.InvalidInput::class.java) {
                s.setPositionOnFloor(2_000_000_000L, 7, 20.0, 11.5, 1.0)
            }
        }
        PositioningSession(map, config).use { s ->
            s.setPosition(1_000_000_000L, 20.0, 11.5, 1.0)
            s.flush()
            val p = s.estimate()!!
            assertEquals(0, p.floor)
            assertNull("a map without georeference has no latitude", p.latitudeDeg)
        }
    }

    /** A phone held flat, walking at 1.8 steps/s: vertical bounce plus sway, 50 Hz. */
    private fun walkAccel(n: Int, t0: Long = 1_000_000_000L): Pair<LongArray, FloatArray> {
        val t = LongArray(n) { t0 + it * 20_000_000L }
        val v = FloatArray(3 * n)
        for (i in 0 until n) {
            val s = i * 0.02
            v[3 * i] = (0.3 * sin(2 * PI * 0.9 * s)).toFloat()
            v[3 * i + 1] = (0.8 * sin(2 * PI * 1.8 * s + 0.7)).toFloat()
            v[3 * i + 2] = (9.81 + 1.5 * sin(2 * PI * 1.8 * s)).toFloat()
        }
        return t to v
    }

    @Test
    fun startsAtATapAndWalks() {
        PositioningSession(map, config).use { s ->
            s.setPosition(1_000_000_000L, 20.0, 11.5, 1.0)
            // In time order with the samples: nothing yet, then the tap once flushed.
            assertNull(s.estimate())
            s.flush()
            assertEquals(20.0, s.estimate()!!.xM, 2.0)
            val (t, v) = walkAccel(1500)
            for (i in t.indices) {
                s.pushAccelerometer(t[i], v[3 * i], v[3 * i + 1], v[3 * i + 2])
                s.pushGyroscope(t[i], 0f, 0f, 0f)
                s.pushMagnetometer(t[i], 0f, 22f, -40f)
            }
            val st = s.stats()
            assertEquals(4500uL, st.eventsAccepted)
            assertTrue("steps ${st.steps}", st.steps > 20uL)
        }
    }

    @Test
    fun jniBatchesEqualPerSamplePushes() {
        val (t, v) = walkAccel(2000)
        val a = PositioningSession(map, config)
        val b = PositioningSession(map, config)
        for (s in listOf(a, b)) s.setPosition(t[0], 20.0, 11.5, 1.0)
        var used = 0
        for (start in 0 until t.size step 100) {
            used += NativeSensors.pushImuBatch(a.nativeHandle(), NativeSensors.ACCELEROMETER,
                t.copyOfRange(start, start + 100), v.copyOfRange(3 * start, 3 * start + 300), 100)
        }
        for (i in t.indices) b.pushAccelerometer(t[i], v[3 * i], v[3 * i + 1], v[3 * i + 2])
        assertEquals(2000, used)
        assertEquals(b.stats(), a.stats())
        assertEquals(b.estimate(), a.estimate())
        a.close(); b.close()
    }

    @Test
    fun badInputGivesTypedExceptions() {
        val s = PositioningSession(map, config)
        assertThrows(LodestoneException.InvalidInput::class.java) { s.pushAccelerometer(10L, Float.NaN, 0f, 9.8f) }
        s.pushAccelerometer(20L, 0f, 0f, 9.8f)
        assertThrows(LodestoneException.InvalidInput::class.java) { s.pushAccelerometer(15L, 0f, 0f, 9.8f) }
        val h = s.nativeHandle()
        // Wrong array lengths and an unknown sensor id on the JNI path.
        assertThrows(IllegalArgumentException::class.java) {
            NativeSensors.pushImuBatch(h, NativeSensors.ACCELEROMETER, LongArray(4), FloatArray(5), 4)
        }
        assertThrows(IllegalArgumentException::class.java) {
            NativeSensors.pushImuBatch(h, 42, LongArray(1), FloatArray(3), 1)
        }
        // A NaN inside a batch: the others are used, then the exception says so.
        val e = assertThrows(IllegalArgumentException::class.java) {
            NativeSensors.pushImuBatch(h, NativeSensors.ACCELEROMETER, longArrayOf(30, 40),
                floatArrayOf(0f, 0f, 9.8f, Float.NaN, 0f, 9.8f), 2)
        }
        assertTrue(e.message!!, e.message!!.contains("1 of 2"))
        assertEquals(2uL, s.stats().eventsAccepted)
        // A closed session's handle, and one never issued.
        s.close()
        assertThrows(IllegalStateException::class.java) {
            NativeSensors.pushImuBatch(h, NativeSensors.ACCELEROMETER, LongArray(1), FloatArray(3), 1)
        }
        assertThrows(IllegalStateException::class.java) {
            NativeSensors.pushImuBatch(-5L, NativeSensors.ACCELEROMETER, LongArray(1), FloatArray(3), 1)
        }
        // A corrupt map.
        val bad = map.copyOf().also { it[it.size / 2] = (it[it.size / 2].toInt() xor 0x5a).toByte() }
        assertThrows(LodestoneException.InvalidMap::class.java) { PositioningSession(bad, config) }
        assertThrows(LodestoneException.InvalidMap::class.java) { PositioningSession(ByteArray(3), config) }
    }

    @Test
    fun aRustPanicIsAnInternalExceptionAndTheLibraryGoesOn() {
        val e = assertThrows(InternalException::class.java) { lodestoneTestPanic("expected panic from the test hook") }
        assertTrue(e.message!!, e.message!!.contains("expected panic"))
        assertEquals(lodestoneVersion(), lodestoneVersion())
        PositioningSession(map, config).close()
    }

    @Test
    fun stopThenCloseAreDefined() {
        val s = PositioningSession(map, config)
        val handle = s.nativeHandle()
        s.setPosition(1_000_000_000L, 20.0, 11.5, 1.0)
        s.stop()
        // Stopped: typed errors, no position, the JNI handle gone, counters still readable.
        assertThrows(LodestoneException.Stopped::class.java) { s.pushAccelerometer(2_000_000_000L, 0f, 0f, 9.8f) }
        assertThrows(LodestoneException.Stopped::class.java) { s.setPosition(2_000_000_000L, 1.0, 1.0, 1.0) }
        assertThrows(IllegalStateException::class.java) {
            NativeSensors.pushImuBatch(handle, NativeSensors.ACCELEROMETER, longArrayOf(1L), floatArrayOf(0f, 0f, 9.8f), 1)
        }
        assertNull(s.estimate())
        s.stats()
        s.stop()
        // Closed (the object freed): the bindings refuse every call.
        s.close()
        assertThrows(IllegalStateException::class.java) { s.estimate() }
        s.close()
    }

    @Test
    fun twoThreadsPushWhileAThirdReads() {
        val s = PositioningSession(map, config)
        val heard = CopyOnWriteArrayList<Position>()
        s.setListener(object : PositionListener {
            override fun onPosition(position: Position) { heard.add(position) }
        })
        val (t, v) = walkAccel(3000)
        s.setPosition(t[0], 20.0, 11.5, 1.0)
        val accel = thread {
            val batcher = SensorBatcher(s, NativeSensors.ACCELEROMETER, 50)
            for (i in t.indices) batcher.add(t[i], floatArrayOf(v[3 * i], v[3 * i + 1], v[3 * i + 2]))
            batcher.flush()
        }
        val gyro = thread {
            for (i in t.indices) s.pushGyroscope(t[i], 0f, 0f, 0.01f)
        }
        var reads = 0
        while (accel.isAlive || gyro.isAlive) {
            s.estimate()?.let { assertTrue(it.xM.isFinite() && it.yM.isFinite()) }
            s.stats()
            reads++
        }
        accel.join(); gyro.join()
        assertTrue(reads > 0)
        assertEquals(6000uL, s.stats().eventsAccepted)
        assertTrue("heard ${heard.size}", heard.size > 10)
        assertTrue("a set position is a fix", heard.all { it.fixed })
        s.close()
    }

    @Test
    fun aSurveyRecorderWritesALogTheToolsRead() {
        val f = File.createTempFile("survey", ".mcap")
        SurveyRecorder(f.path, "JVM test").use { r ->
            val (t, v) = walkAccel(200)
            for (i in t.indices) r.recordAccelerometer(t[i], v[3 * i], v[3 * i + 1], v[3 * i + 2])
            r.addWaypoint(t[0], 1.0, 2.0)
            r.recordWifiScan(t[199], listOf(WifiReading("aa:bb:cc:dd:ee:01", "lab", -61f, 2412u, t[199])))
            assertEquals(202uL, r.events())
            r.finish()
            assertThrows(LodestoneException.Io::class.java) { r.flush() }
        }
        assertTrue(f.length() > 100)
        File(System.getenv("LODESTONE_RECORDED_LOG") ?: return).writeBytes(f.readBytes())
    }

    /**
     * Replay parity: the simulated walk pushed as a phone delivers it — IMU in per-sensor JNI
     * batches of 64, Wi-Fi scans one by one through uniffi, the start as a tap — gives exactly
     * the estimates `lodestone locate` wrote for the same log, map and seed.
     */
    @Test
    fun aReplayThroughKotlinEqualsLocateBitForBit() {
        val log = RecordedLog.open(System.getenv("LODESTONE_PARITY_LOG") ?: return)
        val want = RecordedLog.open(System.getenv("LODESTONE_PARITY_ESTIMATES")!!).events()
            .filterIsInstance<LoggedEvent.Estimate>().map { it.position }
        val s = PositioningSession(map, sessionConfigDefault())
        val got = ArrayList<Position>()
        s.setListener(object : PositionListener {
            override fun onPosition(position: Position) { got.add(position) }
        })
        val batchers = HashMap<Int, SensorBatcher>()
        var started = false
        for (e in log.events()) {
            when (e) {
                is LoggedEvent.Imu -> batchers.getOrPut(e.sensor) { SensorBatcher(s, e.sensor, 64) }
                    .add(e.tNs, e.values.toFloatArray())
                is LoggedEvent.Wifi -> s.pushWifiScan(e.tNs, e.entries)
                is LoggedEvent.Waypoint -> if (!started) { s.setPosition(e.tNs, e.xM, e.yM, 0.5); started = true }
                is LoggedEvent.Estimate -> {}
            }
        }
        batchers.values.forEach { it.flush() }
        s.flush()
        assertTrue("${want.size} estimates", want.size > 100)
        assertEquals(want.size, got.size)
        // A log keeps the floor's ordinal; its name and the WGS84 position come from the map.
        assertTrue(got.all { it.floorName == "office" })
        assertEquals(want, got.map { it.copy(floorName = null) })
        s.close()
    }

    @Test
    fun positionsFlowFollowsTheWalk() = runBlocking {
        val s = PositioningSession(map, config)
        val (t, v) = walkAccel(1500)
        val got = async(Dispatchers.Default) { s.positions().take(5).toList() }
        Thread.sleep(200) // let the collector install its listener
        s.setPosition(t[0], 20.0, 11.5, 1.0)
        NativeSensors.pushImuBatch(s.nativeHandle(), NativeSensors.ACCELEROMETER, t, v, t.size)
        s.flush()
        val list = got.await()
        assertEquals(5, list.size)
        assertTrue(list.zipWithNext().all { (a, b) -> a.tNs <= b.tNs })
        s.close()
    }
}
