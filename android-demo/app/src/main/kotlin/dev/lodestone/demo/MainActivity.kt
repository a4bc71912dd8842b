package dev.lodestone.demo

import android.content.Context
import android.graphics.Canvas
import android.graphics.Color
import android.graphics.Paint
import android.graphics.Path
import android.hardware.SensorManager
import android.net.wifi.WifiManager
import android.os.Bundle
import android.os.SystemClock
import android.view.MotionEvent
import android.view.View
import android.widget.Button
import android.widget.LinearLayout
import android.widget.TextView
import androidx.appcompat.app.AppCompatActivity
import androidx.lifecycle.lifecycleScope
import dev.lodestone.*
import dev.lodestone.android.LodestoneSensorListener
import dev.lodestone.android.WifiScanReceiver
import java.io.File
import kotlinx.coroutines.Dispatchers
import kotlinx.coroutines.Job
import kotlinx.coroutines.delay
import kotlinx.coroutines.launch
import kotlinx.coroutines.withContext
import org.json.JSONObject

/**
 * Live positioning on a floor plan, a survey recorder and a replay mode.
 *
 * Put `floor.lsmap` (from `lodestone map build`) and `floorplan.geojson` in the app's files
 * directory (`adb push … /sdcard/Android/data/dev.lodestone.demo/files/`). Tap the map to tell
 * the app where you are (live) or where you stand (survey: each tap is a waypoint).
 */
class MainActivity : AppCompatActivity() {
    private lateinit var floor: FloorView
    private lateinit var status: TextView
    private var session: PositioningSession? = null
    private var sensors: LodestoneSensorListener? = null
    private var recorder: SurveyRecorder? = null
    private var scans: Job? = null

    override fun onCreate(savedInstanceState: Bundle?) {
        super.onCreate(savedInstanceState)
        val dir = getExternalFilesDir(null) ?: filesDir
        floor = FloorView(this, File(dir, "floorplan.geojson").takeIf { it.exists() }?.readText())
        status = TextView(this)
        val live = Button(this).apply { text = "Live" }
        val survey = Button(this).apply { text = "Survey" }
        val replay = Button(this).apply { text = "Replay" }
        val buttons = LinearLayout(this).apply { addView(live); addView(survey); addView(replay) }
        setContentView(LinearLayout(this).apply {
            orientation = LinearLayout.VERTICAL
            addView(buttons); addView(status)
            addView(floor, LinearLayout.LayoutParams(LinearLayout.LayoutParams.MATCH_PARENT, 0, 1f))
        })
        val map = File(dir, "floor.lsmap")
        if (!map.exists()) {
            status.text = "no floor.lsmap in $dir"
            return
        }
        live.setOnClickListener { startLive(map.readBytes(), null) }
        survey.setOnClickListener {
            val log = File(dir, "survey-${System.currentTimeMillis()}.mcap")
            recorder = SurveyRecorder(log.path, android.os.Build.MODEL)
            startLive(map.readBytes(), recorder)
            status.text = "recording ${log.name}: tap where you stand"
        }
        replay.setOnClickListener { replay(map.readBytes(), File(dir, "replay.mcap")) }
        floor.onTap = { x, y ->
            val t = SystemClock.elapsedRealtimeNanos()
            recorder?.addWaypoint(t, x, y)
            session?.setPosition(t, x, y, 2.0)
        }
    }

    private fun startLive(map: ByteArray, rec: SurveyRecorder?) {
        stopAll()
        val s = PositioningSession(map, sessionConfigDefault())
        session = s
        lifecycleScope.launch { s.positions().collect { p -> runOnUiThread { floor.show(p); status.text = describe(p) } } }
        sensors = LodestoneSensorListener(getSystemService(Context.SENSOR_SERVICE) as SensorManager, s, rec).also { it.start() }
        val wifi = applicationContext.getSystemService(Context.WIFI_SERVICE) as WifiManager
        val receiver = WifiScanReceiver(wifi, s, rec).also { it.register(this) }
        // A scan every 10 s: under Android's limit of 4 per 2 minutes the OS refuses the rest,
        // and the four it grants are spread as the SDK's throttled mode spreads them
        // (PhoneConfig::throttled_gap_s).
        scans = lifecycleScope.launch { while (true) { receiver.requestScan(); delay(10_000) } }
    }

    /** Pushes a recorded log through the session as fast as it goes, drawing every position. */
    private fun replay(map: ByteArray, log: File) {
        stopAll()
        if (!log.exists()) { status.text = "no ${log.name}"; return }
        val s = PositioningSession(map, sessionConfigDefault())
        session = s
        lifecycleScope.launch { s.positions().collect { p -> runOnUiThread { floor.show(p) } } }
        lifecycleScope.launch(Dispatchers.Default) {
            val batchers = HashMap<Int, SensorBatcher>()
            var started = false
            for (e in RecordedLog.open(log.path).events()) {
                when (e) {
                    is LoggedEvent.Imu -> batchers.getOrPut(e.sensor) { SensorBatcher(s, e.sensor) }.add(e.tNs, e.values.toFloatArray())
                    is LoggedEvent.Wifi -> s.pushWifiScan(e.tNs, e.entries)
                    is LoggedEvent.Waypoint -> if (!started) { s.setPosition(e.tNs, e.xM, e.yM, 0.5); started = true }
                    is LoggedEvent.Estimate -> {}
                }
            }
            batchers.values.forEach { it.flush() }
            s.flush()
            withContext(Dispatchers.Main) { status.text = "replayed ${log.name}: ${s.stats()}" }
        }
    }

    private fun describe(p: Position) = "x %.1f m  y %.1f m  ± %.1f m".format(p.xM, p.yM, p.accuracyM)

    private fun stopAll() {
        scans?.cancel(); scans = null
        sensors?.stop(); sensors = null
        recorder?.finish(); recorder = null
        session?.close(); session = null
    }

    override fun onDestroy() {
        stopAll()
        super.onDestroy()
    }
}

/** Draws the floor plan's polygons, the position and its accuracy circle; reports taps in metres. */
class FloorView(context: Context, geojson: String?) : View(context) {
    var onTap: ((Double, Double) -> Unit)? = null
    private val rings: List<List<Pair<Double, Double>>> = geojson?.let(::parseRings) ?: emptyList()
    private var position: Position? = null
    private val wall = Paint().apply { color = Color.DKGRAY; style = Paint.Style.STROKE; strokeWidth = 3f; isAntiAlias = true }
    private val dot = Paint().apply { color = Color.rgb(30, 110, 230); isAntiAlias = true }
    private val halo = Paint().apply { color = Color.argb(60, 30, 110, 230); isAntiAlias = true }
    private val xs get() = rings.flatten().map { it.first }
    private val ys get() = rings.flatten().map { it.second }

    fun show(p: Position) { position = p; invalidate() }

    private fun scale(): Triple<Float, Double, Double> {
        if (rings.isEmpty()) return Triple(10f, 0.0, 0.0)
        val (x0, x1, y0, y1) = listOf(xs.min(), xs.max(), ys.min(), ys.max())
        val s = minOf(width / (x1 - x0), height / (y1 - y0)).toFloat() * 0.95f
        return Triple(s, x0, y1)
    }

    override fun onDraw(canvas: Canvas) {
        val (s, x0, yTop) = scale()
        fun px(x: Double) = ((x - x0) * s).toFloat()
        fun py(y: Double) = ((yTop - y) * s).toFloat()
        for (r in rings) {
            val path = Path()
            r.forEachIndexed { i, (x, y) -> if (i == 0) path.moveTo(px(x), py(y)) else path.lineTo(px(x), py(y)) }
            canvas.drawPath(path, wall)
        }
        position?.let {
            canvas.drawCircle(px(it.xM), py(it.yM), (it.accuracyM * s).toFloat(), halo)
            canvas.drawCircle(px(it.xM), py(it.yM), 12f, dot)
        }
    }

    override fun onTouchEvent(e: MotionEvent): Boolean {
        if (e.action == MotionEvent.ACTION_UP) {
            val (s, x0, yTop) = scale()
            onTap?.invoke(x0 + e.x / s, yTop - e.y / s)
        }
        return true
    }
}

/** Polygon rings (and line strings) of a GeoJSON FeatureCollection in metres. */
private fun parseRings(text: String): List<List<Pair<Double, Double>>> {
    val out = ArrayList<List<Pair<Double, Double>>>()
    val features = JSONObject(text).getJSONArray("features")
    for (i in 0 until features.length()) {
        val g = features.getJSONObject(i).optJSONObject("geometry") ?: continue
        val c = g.getJSONArray("coordinates")
        val lines = when (g.getString("type")) {
            "Polygon" -> (0 until c.length()).map { c.getJSONArray(it) }
            "LineString" -> listOf(c)
            else -> emptyList()
        }
        for (l in lines) out.add((0 until l.length()).map { l.getJSONArray(it).let { p -> p.getDouble(0) to p.getDouble(1) } })
    }
    return out
}
