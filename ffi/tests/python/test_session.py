"""The phone SDK from Python (generated uniffi bindings). Run by scripts/test-bindings.sh with
LODESTONE_TEST_MAP (a map of the simulated office) and the bindings on PYTHONPATH."""
import math
import os
import threading
import unittest

import lodestone_ffi as lo

MAP = open(os.environ["LODESTONE_TEST_MAP"], "rb").read()
# Two floors of the office (ordinals 0 "Ground" and 1 "First"), georeferenced at 47.3769 N
# 8.5417 E, north-up.
VENUE = open(os.environ["LODESTONE_TEST_VENUE"], "rb").read()


def walk(n, t0=1_000_000_000):
    ts = [t0 + i * 20_000_000 for i in range(n)]
    vals = []
    for i in range(n):
        s = i * 0.02
        vals += [0.3 * math.sin(2 * math.pi * 0.9 * s), 0.8 * math.sin(2 * math.pi * 1.8 * s + 0.7),
                 9.81 + 1.5 * math.sin(2 * math.pi * 1.8 * s)]
    return ts, vals


def config(**kw):
    c = lo.session_config_default()
    c.particles = 300
    for k, v in kw.items():
        setattr(c, k, v)
    return c


class SessionTest(unittest.TestCase):
    def test_batches_equal_single_pushes(self):
        ts, vals = walk(1500)
        a, b = lo.PositioningSession(MAP, config()), lo.PositioningSession(MAP, config())
        for s in (a, b):
            s.set_position(ts[0], 20.0, 11.5, 1.0)
        self.assertEqual(a.push_imu_batch(1, ts, vals), 1500)
        for i, t in enumerate(ts):
            b.push_accelerometer(t, *vals[3 * i:3 * i + 3])
        self.assertEqual(a.stats(), b.stats())
        self.assertEqual(a.estimate(), b.estimate())
        self.assertGreater(a.stats().steps, 20)
        self.assertTrue(a.estimate().fixed, "a set position is a fix")

    def test_bad_input_raises_typed_errors(self):
        s = lo.PositioningSession(MAP, config())
        with self.assertRaises(lo.LodestoneError.InvalidInput):
            s.push_accelerometer(10, float("nan"), 0.0, 9.8)
        with self.assertRaises(lo.LodestoneError.InvalidInput):
            s.push_imu_batch(99, [1], [0.0, 0.0, 9.8])
        with self.assertRaises(lo.LodestoneError.InvalidInput):
            s.push_imu_batch(1, [1, 2], [0.0] * 5)
        with self.assertRaises(lo.LodestoneError.InvalidMap):
            lo.PositioningSession(MAP[: len(MAP) // 2], config())
        with self.assertRaises(lo.LodestoneError.InvalidInput):
            lo.PositioningSession(MAP, config(particles=0))
        with self.assertRaises(lo.InternalError):
            lo.lodestone_test_panic("expected panic from the test hook")
        s.push_wifi_scan(20, [lo.WifiReading(bssid="zz", ssid="", rssi_dbm=-50.0, frequency_mhz=2412, last_seen_ns=20)])
        self.assertEqual(s.stats().rejected_bad_bssid, 1)

    def test_listener_and_threads(self):
        s = lo.PositioningSession(MAP, config())
        heard = []

        class L(lo.PositionListener):
            def on_position(self, position):
                heard.append(position)

        s.set_listener(L())
        ts, vals = walk(1500)
        s.set_position(ts[0], 20.0, 11.5, 1.0)
        t1 = threading.Thread(target=lambda: s.push_imu_batch(1, ts, vals))
        t2 = threading.Thread(target=lambda: s.push_imu_batch(2, ts, [0.0] * len(vals)))
        t1.start(); t2.start()
        while t1.is_alive() or t2.is_alive():
            e = s.estimate()
            if e is not None:
                self.assertTrue(math.isfinite(e.x_m))
        t1.join(); t2.join()
        self.assertEqual(s.stats().events_accepted, 3000)
        self.assertGreater(len(heard), 0)


    def test_venue_positions_carry_floor_and_wgs84(self):
        s = lo.PositioningSession(VENUE, config())
        self.assertEqual([(f.ordinal, f.name) for f in s.floors()], [(0, "Ground"), (1, "First")])
        self.assertEqual(s.venue_id(), "office")
        s.set_position_on_floor(1_000_000_000, 1, 20.0, 11.5, 1.0)
        s.flush()
        p = s.estimate()
        self.assertEqual((p.floor, p.floor_name, p.floor_probability), (1, "First", 1.0))
        # x m east and y m north of the origin (WGS84 metres per degree at 47.3769°), to 1 mm.
        self.assertAlmostEqual(p.latitude_deg, 47.3769 + p.y_m / 111_178.19, delta=1e-8)
        self.assertAlmostEqual(p.longitude_deg, 8.5417 + p.x_m / 75_519.51, delta=1e-8)
        self.assertAlmostEqual(p.x_m, 20.0, delta=1.0)
        with self.assertRaises(lo.LodestoneError.InvalidInput):
            s.set_position_on_floor(2_000_000_000, 7, 20.0, 11.5, 1.0)
        # A GNSS fix at the entrance, floor unknown: both floors hold the place.
        s.set_position_wgs84(3_000_000_000, p.latitude_deg, p.longitude_deg, 2.0, None)
        s.flush()
        q = s.estimate()
        self.assertAlmostEqual(q.x_m, 20.0, delta=3.0)
        self.assertIn(q.floor, (0, 1))
        self.assertAlmostEqual(q.floor_probability, 0.5, delta=1e-9)


if __name__ == "__main__":
    unittest.main(verbosity=2)
